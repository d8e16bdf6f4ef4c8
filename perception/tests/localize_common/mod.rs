//! Fixtures for the localisation tests: the lab map, hand-made rooms, and synthetic scans cast
//! exactly against the grid (ray–cell-edge intersections), so a test knows the true pose.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::{load_map, OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

use perception::localize::ScanGeometry;

/// URG-04LX steps 44…725: 682 beams of 2π/1024 from −2.086214 rad.
pub const BEAMS: usize = 682;
pub const GEOMETRY: ScanGeometry = ScanGeometry { start_angle: -2.086_213_871_740_830_5, angle_increment: std::f64::consts::TAU / 1024.0, max_range: 5.6 };

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn perception_config() -> PerceptionConfig {
    config::load(&repo().join("configs/perception.toml")).unwrap()
}

pub fn robot_config() -> RobotConfig {
    config::load(&repo().join("configs/robot.toml")).unwrap()
}

pub fn lab() -> OccupancyGrid {
    load_map(&repo().join("maps/lab.yaml")).unwrap().1
}

/// A walled rectangle: free inside [0, w] × [0, h], 5 cm walls, 1 cm cells, origin (−0.1, −0.1).
pub fn room(w: f64, h: f64) -> OccupancyGrid {
    let res = 0.01;
    let (cols, rows) = (((w + 0.2) / res).round() as usize, ((h + 0.2) / res).round() as usize);
    let mut grid = OccupancyGrid::filled(cols, rows, res, Pose2::new(-0.1, -0.1, 0.0), -1);
    for iy in 0..rows as i64 {
        for ix in 0..cols as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            if (0.0..=w).contains(&x) && (0.0..=h).contains(&y) {
                grid.set(ix, iy, FREE);
            } else if (-0.05..=w + 0.05).contains(&x) && (-0.05..=h + 0.05).contains(&y) {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    grid
}

/// Marks the cells whose centres lie in the box occupied.
pub fn add_box(grid: &mut OccupancyGrid, x0: f64, y0: f64, x1: f64, y1: f64) {
    for iy in 0..grid.height as i64 {
        for ix in 0..grid.width as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            if (x0..=x1).contains(&x) && (y0..=y1).contains(&y) {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
}

/// Distance from (x, y) along `angle` to the first occupied cell's boundary (Amanatides–Woo
/// traversal); 0 (no return) beyond `max_range`. The grid must not be rotated.
pub fn raycast(grid: &OccupancyGrid, x: f64, y: f64, angle: f64, max_range: f64) -> f64 {
    let res = grid.resolution;
    let (gx, gy) = ((x - grid.origin.x) / res, (y - grid.origin.y) / res);
    let (dx, dy) = (angle.cos(), angle.sin());
    let (mut ix, mut iy) = (gx.floor() as i64, gy.floor() as i64);
    let step_x = if dx > 0.0 { 1 } else { -1 };
    let step_y = if dy > 0.0 { 1 } else { -1 };
    let next = |g: f64, i: i64, d: f64| if d.abs() < 1e-15 { f64::INFINITY } else if d > 0.0 { (i as f64 + 1.0 - g) / d } else { (g - i as f64) / -d };
    let (mut t_x, mut t_y) = (next(gx, ix, dx), next(gy, iy, dy));
    let (dt_x, dt_y) = (if dx.abs() < 1e-15 { f64::INFINITY } else { 1.0 / dx.abs() }, if dy.abs() < 1e-15 { f64::INFINITY } else { 1.0 / dy.abs() });
    let max_t = max_range / res;
    loop {
        let t = if t_x < t_y {
            ix += step_x;
            let t = t_x;
            t_x += dt_x;
            t
        } else {
            iy += step_y;
            let t = t_y;
            t_y += dt_y;
            t
        };
        if t > max_t {
            return 0.0;
        }
        match grid.get(ix, iy) {
            None => return 0.0,
            Some(v) if v > 50 => return t * res,
            _ => {}
        }
    }
}

/// A 682-beam scan of `grid` from `map_from_base` with the laser at `base_from_laser`, with
/// Gaussian-like range noise of standard deviation `noise` (sum of uniforms) and a fixed seed.
pub fn scan(grid: &OccupancyGrid, map_from_base: Pose2, base_from_laser: Pose2, noise: f64, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let laser = map_from_base.compose(&base_from_laser);
    (0..BEAMS)
        .map(|i| {
            let r = raycast(grid, laser.x, laser.y, laser.theta + GEOMETRY.angle(i), 5.6);
            if r == 0.0 {
                return 0.0;
            }
            // Irwin–Hall: sum of 12 uniforms − 6 has unit variance.
            let n: f64 = (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0;
            r + noise * n
        })
        .collect()
}

pub fn laser_mount() -> Pose2 {
    robot_config().laser.base_from_laser()
}
