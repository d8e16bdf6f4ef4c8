//! Which beams of a scan pass through a wall of the map at a pose: the only beams that
//! contradict the map (issue 13, the soak's false LOST). A beam that ends short of the map's
//! wall along its direction hit something the map does not have — a box, a person — and the
//! map cannot say it is wrong: that is occlusion, the beam model's "unexpected object" term
//! (Thrun et al., "Probabilistic Robotics", §6.3.1). A beam that ends well beyond a mapped wall
//! went through it, which at a correct pose cannot happen: the "through wall" count is the
//! evidence against the pose that survives any number of unknown objects in view.

use shared_types::Pose2;

use super::Cloud;

/// A beam whose line passes this close (m) to a wall segment of the map crosses it. Well below
/// the sensor noise: a beam grazing a wall along its length stays farther than this from it,
/// except within a few degrees of parallel.
const CROSSING_M: f64 = 0.005;
/// Only walls more than this (m) before the reading count: the reading's own wall lies within
/// the range noise (1 cm) plus a few centimetres of pose error of it.
pub const THROUGH_TOLERANCE_M: f64 = 0.1;
/// Sphere-tracing step when no wall is within it (m): the map cloud's lookup answers "farther
/// than this" from its table alone.
const FAR_STEP_M: f64 = 0.1;

/// How many of `points_in_base` (in `base`), seen from the laser at `base_from_laser`, lie beyond
/// a wall of `map` at `pose` (`map_from_base`): beams that crossed a wall segment more than
/// [`THROUGH_TOLERANCE_M`] before their reading. Sphere tracing along each beam on the cloud's
/// exact segment distances (a step of the distance to the nearest wall cannot jump over one).
pub fn through_walls(map: &Cloud, points_in_base: &[[f64; 2]], pose: Pose2, base_from_laser: &Pose2) -> usize {
    let laser = pose.compose(base_from_laser);
    points_in_base.iter().filter(|p| through_wall(map, &laser, pose.transform_point(p[0], p[1]))).count()
}

/// The beam from `laser` (`map_from_laser`) to `end` (in `map`) crosses a wall of `map` more
/// than [`THROUGH_TOLERANCE_M`] before its reading.
fn through_wall(map: &Cloud, laser: &Pose2, (ex, ey): (f64, f64)) -> bool {
    let (dx, dy) = (ex - laser.x, ey - laser.y);
    let length = dx.hypot(dy);
    let end = length - THROUGH_TOLERANCE_M;
    if end <= 0.0 {
        return false;
    }
    let (ux, uy) = (dx / length, dy / length);
    let mut t = 0.0;
    while t < end {
        let q = [laser.x + t * ux, laser.y + t * uy];
        let step = match map.closest_within(q, FAR_STEP_M) {
            None => FAR_STEP_M,
            Some(c) if c.d2 < CROSSING_M * CROSSING_M => return true,
            Some(c) => c.d2.sqrt().max(CROSSING_M),
        };
        t += step;
    }
    false
}

/// A scan split at a pose into what the map can explain and what it cannot speak to (issue 13,
/// the soak's stalls with boxes in view).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Split {
    /// The points (in `base`) the map can judge: those within the distance of a wall (the map
    /// explains them) and those beyond a wall (it contradicts them). In that order.
    pub wall: Vec<[f64; 2]>,
    /// How many of `wall` lie within the distance of a wall.
    pub near: usize,
    /// How many of `wall` lie beyond a wall (never excused: a kidnap or a wrong pose shows so).
    pub through: usize,
    /// How many points were excused as occluders: farther than the distance from any wall and
    /// short of the map's wall along their beam, in the map's free space.
    pub occluders: usize,
}

impl Split {
    /// The share of the judged points the map explains: `near / wall` (0 when none is left).
    pub fn explained(&self) -> f64 {
        if self.wall.is_empty() {
            0.0
        } else {
            self.near as f64 / self.wall.len() as f64
        }
    }
}

/// Splits `points_in_base` placed at `pose` into wall points and occluders: a point farther than
/// `distance_m` from every wall whose beam passes no wall before it lies in front of the map's
/// wall, on something the map lacks (Thrun et al., "Probabilistic Robotics", §6.3.1, the
/// unexpected-object term): consistent with the map whatever the pose, so evidence for none.
pub fn split_occluders(map: &Cloud, points_in_base: &[[f64; 2]], pose: Pose2, base_from_laser: &Pose2, distance_m: f64) -> Split {
    let laser = pose.compose(base_from_laser);
    let mut split = Split::default();
    let mut through = Vec::new();
    for p in points_in_base {
        let (x, y) = pose.transform_point(p[0], p[1]);
        if map.closest_within([x, y], distance_m).is_some() {
            split.wall.push(*p);
        } else if through_wall(map, &laser, (x, y)) {
            through.push(*p);
        } else {
            split.occluders += 1;
        }
    }
    split.near = split.wall.len();
    split.through = through.len();
    split.wall.extend(through);
    split
}
