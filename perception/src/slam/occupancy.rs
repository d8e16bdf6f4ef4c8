//! The occupancy grid from the optimised poses: each beam is ray-cast (Bresenham) through the
//! cells it crossed (a pass) to the cell it ended in (a hit), and each cell keeps both counts.
//! A cell's occupancy is its reflection rate hits / (hits + passes), the counting model of
//! GMapping (Grisetti, Stachniss, Burgard 2007; Hähnel et al. 2003 "reflection maps"), thresholded
//! at map_saver's occupied 0.65.
//!
//! Why not hit/miss log-odds (Thrun et al., "Probabilistic Robotics" §9.2): with range noise of
//! half a cell (the URG's σ ≈ 1 cm on a 2 cm grid) the cell in front of a wall face ends about
//! half of the beams reaching it, and log-odds with the usual hit 0.7 / miss 0.4 call any cell
//! with a hit rate above ~0.3 occupied: every wall came out two cells thick, the extra cell in
//! free space (issue 12: 20 % of built occupied cells in true free space). Counted, that cell
//! reflects ~0.5 of its beams, the cell holding the face ~0.95, the next one in front ~0.02.
//! A cell beams reached is free unless it reflects the majority of them; one no beam reached is
//! unknown.

use shared_types::map::{OccupancyGrid, FREE, OCCUPIED, UNKNOWN};
use shared_types::Pose2;

use super::ScanInput;

/// map_saver's occupied threshold, applied to the reflection rate.
const OCCUPIED_RATE: f32 = 0.65;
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
    // (hits, passes) per cell.
    let mut counts = vec![(0u32, 0u32); width * height];
    let cell = |x: f64, y: f64| (((x - origin.x) / resolution).floor() as i64, ((y - origin.y) / resolution).floor() as i64);
    for (scan, pose) in scans.iter().zip(poses) {
        let laser = pose.compose(&scan.base_from_laser);
        let (ox, oy) = cell(laser.x, laser.y);
        for p in scan.points.iter().filter(|p| p[0].hypot(p[1]) <= range) {
            let (x, y) = pose.transform_point(p[0], p[1]);
            let (hx, hy) = cell(x, y);
            raycast(ox, oy, hx, hy, |ix, iy| {
                if let Some(c) = index(ix, iy, width, height).map(|i| &mut counts[i]) {
                    c.1 += 1;
                }
            });
            if let Some(c) = index(hx, hy, width, height).map(|i| &mut counts[i]) {
                // The ray visited its own end cell as a pass: that one was a hit.
                c.1 = c.1.saturating_sub(1);
                c.0 += 1;
            }
        }
    }
    let cells = counts
        .iter()
        .map(|&(hits, passes)| match hits + passes {
            0 => UNKNOWN,
            seen if hits as f32 >= OCCUPIED_RATE * seen as f32 => OCCUPIED,
            _ => FREE,
        })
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
