//! The occupancy grid from the optimised poses: each beam is ray-cast (Bresenham) through the
//! cells it crossed (miss) to the cell it hit (hit), in log-odds (Thrun, Burgard, Fox,
//! "Probabilistic Robotics", §9.2, with the hit/miss probabilities Cartographer uses: 0.55/0.49
//! would be too timid for one pass; 0.7/0.4 converge in a few scans), then thresholded into
//! map_server's trinary values.

use shared_types::map::{OccupancyGrid, FREE, OCCUPIED, UNKNOWN};
use shared_types::Pose2;

use super::ScanInput;

const HIT_LOG_ODDS: f32 = 0.847; // ln(0.7/0.3)
const MISS_LOG_ODDS: f32 = -0.405; // ln(0.4/0.6)
const CLAMP: f32 = 10.0;
/// map_server's trinary thresholds as map_saver writes them (occupied 0.65, free 0.196).
const OCCUPIED_LOG_ODDS: f32 = 0.619; // ln(0.65/0.35)
const FREE_LOG_ODDS: f32 = -1.411; // ln(0.196/0.804)
/// A grid larger than this is refused rather than allocated (a 10 km × 10 km floor at 5 cm).
pub const MAX_CELLS: usize = 200_000_000;

/// Builds the grid; beams longer than `range` (m) are not used. `None` when the grid would
/// exceed [`MAX_CELLS`].
pub fn grid(scans: &[ScanInput], poses: &[Pose2], resolution: f64, range: f64) -> Option<OccupancyGrid> {
    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let mut extend = |x: f64, y: f64| {
        min = [min[0].min(x), min[1].min(y)];
        max = [max[0].max(x), max[1].max(y)];
    };
    for (scan, pose) in scans.iter().zip(poses) {
        extend(pose.x, pose.y);
        for p in scan.points.iter().filter(|p| p[0].hypot(p[1]) <= range) {
            let (x, y) = pose.transform_point(p[0], p[1]);
            extend(x, y);
        }
    }
    let margin = 5.0 * resolution;
    let origin = Pose2::new(((min[0] - margin) / resolution).floor() * resolution, ((min[1] - margin) / resolution).floor() * resolution, 0.0);
    let width = ((max[0] + margin - origin.x) / resolution).ceil() as usize + 1;
    let height = ((max[1] + margin - origin.y) / resolution).ceil() as usize + 1;
    if width.checked_mul(height).is_none_or(|n| n > MAX_CELLS) {
        return None;
    }
    let mut log_odds = vec![0.0f32; width * height];
    let cell = |x: f64, y: f64| (((x - origin.x) / resolution).floor() as i64, ((y - origin.y) / resolution).floor() as i64);
    for (scan, pose) in scans.iter().zip(poses) {
        let laser = pose.compose(&scan.base_from_laser);
        let (ox, oy) = cell(laser.x, laser.y);
        for p in scan.points.iter().filter(|p| p[0].hypot(p[1]) <= range) {
            let (x, y) = pose.transform_point(p[0], p[1]);
            let (hx, hy) = cell(x, y);
            raycast(ox, oy, hx, hy, |ix, iy| {
                if let Some(v) = index(ix, iy, width, height).map(|i| &mut log_odds[i]) {
                    *v = (*v + MISS_LOG_ODDS).max(-CLAMP);
                }
            });
            if let Some(i) = index(hx, hy, width, height) {
                // The hit cell's own miss was added by the ray; hits win over their own ray.
                log_odds[i] = (log_odds[i] - MISS_LOG_ODDS + HIT_LOG_ODDS).min(CLAMP);
            }
        }
    }
    let cells = log_odds
        .iter()
        .map(|&l| if l > OCCUPIED_LOG_ODDS { OCCUPIED } else if l < FREE_LOG_ODDS { FREE } else { UNKNOWN })
        .collect();
    Some(OccupancyGrid { width, height, resolution, origin, cells })
}

fn index(ix: i64, iy: i64, width: usize, height: usize) -> Option<usize> {
    (ix >= 0 && iy >= 0 && (ix as usize) < width && (iy as usize) < height).then(|| iy as usize * width + ix as usize)
}

/// Visits every cell of the line from (x0, y0) to (x1, y1), both ends included (Bresenham).
fn raycast(x0: i64, y0: i64, x1: i64, y1: i64, mut visit: impl FnMut(i64, i64)) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        visit(x, y);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}
