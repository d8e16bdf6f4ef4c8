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
    points_in_base
        .iter()
        .filter(|p| {
            let (ex, ey) = pose.transform_point(p[0], p[1]);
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
        })
        .count()
}
