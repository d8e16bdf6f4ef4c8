//! Beam-by-beam agreement of a whole scan with the map seen from a pose: the beam model's
//! negative evidence (Thrun et al., "Probabilistic Robotics", §6.3) that the correlative score
//! lacks. The score only asks whether the points land near walls; in a warehouse of straight
//! shelves many places pass that. A wrong place also shows beams that went through a wall of the
//! map, or came back from where the map has nothing, or did not come back where it has a wall.

use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use crate::localize::{ScanGeometry, DMIN_M};

/// What the beams of one scan say about one pose (counts as `u32`: the refusals that carry two
/// of these stay small to return).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BeamCheck {
    /// Beams with an expectation: a range or "no return", and no unknown cell on the way.
    pub considered: u32,
    /// Beams whose reading matches the map's first wall within the tolerance (or no return with
    /// no wall in range).
    pub agreeing: u32,
    /// Beams that read farther than a wall of the map: they went through it.
    pub through_walls: u32,
    /// Beams that came back short of the map's first wall (or where the map has none in range):
    /// something the map does not have, or a wrong pose.
    pub short: u32,
}

impl BeamCheck {
    /// Agreeing / considered (0 when nothing could be considered).
    pub fn agreement(&self) -> f64 {
        if self.considered == 0 {
            0.0
        } else {
            self.agreeing as f64 / self.considered as f64
        }
    }

    /// Agreeing / (considered − short): the agreement with short beams neutral, as occluders
    /// (issue 13 soak: boxes in view blocked 10–14 % of the beams of the true pose, which then
    /// agreed 0.86–0.90 and was refused against the 0.95 a fix needs). A short beam is also
    /// what a wrong pose shows, so this alone is no veto: [`BeamCheck::agreement`] still bounds
    /// the share of beams on walls, and beams through walls and "no return" where the map has
    /// a wall still disagree.
    pub fn agreement_occluded(&self) -> f64 {
        let unoccluded = self.considered.saturating_sub(self.short);
        if unoccluded == 0 {
            0.0
        } else {
            self.agreeing as f64 / unoccluded as f64
        }
    }
}

/// The first wall along a ray: `Some(range)` to the boundary of the first occupied cell within
/// `max_range`, `None` if there is none (the ray may leave the grid), `Err(())` if an unknown cell
/// comes first (no expectation). Amanatides–Woo cell traversal in the grid frame.
fn first_wall(grid: &OccupancyGrid, x: f64, y: f64, angle: f64, max_range: f64) -> Result<Option<f64>, ()> {
    let res = grid.resolution;
    let (gx, gy) = (x / res, y / res);
    let (dx, dy) = (angle.cos(), angle.sin());
    let (mut ix, mut iy) = (gx.floor() as i64, gy.floor() as i64);
    let (step_x, step_y) = (if dx > 0.0 { 1 } else { -1 }, if dy > 0.0 { 1 } else { -1 });
    let inv = |d: f64| if d.abs() < 1e-12 { f64::INFINITY } else { 1.0 / d.abs() };
    let (dt_x, dt_y) = (inv(dx), inv(dy));
    let mut t_x = if dx > 0.0 { (ix as f64 + 1.0 - gx) * dt_x } else { (gx - ix as f64) * dt_x };
    let mut t_y = if dy > 0.0 { (iy as f64 + 1.0 - gy) * dt_y } else { (gy - iy as f64) * dt_y };
    let max_t = max_range / res;
    let mut t = 0.0;
    while t <= max_t {
        match grid.get(ix, iy) {
            None => return Ok(None),
            Some(v) if v > 50 => return Ok(Some(t * res)),
            Some(v) if v < 0 => return Err(()),
            Some(_) => {}
        }
        if t_x < t_y {
            t = t_x;
            t_x += dt_x;
            ix += step_x;
        } else {
            t = t_y;
            t_y += dt_y;
            iy += step_y;
        }
    }
    Ok(None)
}

/// Checks every beam of `ranges` (m, raw, error codes < 20 mm) from the laser at `map_from_laser`
/// against `grid`, up to `max_range` (m). A reading agrees when within `tolerance` (m) of the
/// map's first wall; the sensor's "no return" (code 0, or at or beyond `max_range`) agrees when
/// the map has no wall within `max_range − tolerance`. Other error codes are not considered.
pub fn check_beams(grid: &OccupancyGrid, map_from_laser: Pose2, ranges: &[f64], geometry: &ScanGeometry, max_range: f64, tolerance: f64) -> BeamCheck {
    let laser_in_grid = grid.origin.inverse().compose(&map_from_laser);
    let mut check = BeamCheck::default();
    for (i, &r) in ranges.iter().enumerate() {
        let no_return = r == 0.0 || r >= max_range;
        if !no_return && r < DMIN_M {
            continue;
        }
        let reach = if no_return { max_range - tolerance } else { r + tolerance };
        let Ok(wall) = first_wall(grid, laser_in_grid.x, laser_in_grid.y, laser_in_grid.theta + geometry.angle(i), reach) else {
            continue;
        };
        check.considered += 1;
        match (no_return, wall) {
            (true, None) => check.agreeing += 1,
            (true, Some(_)) => {}
            (false, Some(e)) if e < r - tolerance => check.through_walls += 1,
            (false, Some(_)) => check.agreeing += 1,
            (false, None) => check.short += 1,
        }
    }
    check
}
