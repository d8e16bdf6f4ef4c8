//! Fixtures of the global-localisation tests: hand-made maps, scans ray-cast exactly against
//! them, and scans of the real maps in `maps/` made by the simulator (`sim::dataset`).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use shared_types::carmen::{read_log, scans_with_truth, LaserScan};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

use perception::localize::ScanGeometry;

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn perception_config() -> PerceptionConfig {
    config::load(&repo().join("configs/perception.toml")).unwrap()
}

pub fn robot_config() -> RobotConfig {
    config::load(&repo().join("configs/robot.toml")).unwrap()
}

/// An L-shaped room with a pillar and a box (no symmetry): free inside, 10 cm walls, unknown
/// outside; `res` cells, origin (−0.5, −0.5).
pub fn l_room(res: f64) -> OccupancyGrid {
    let (w, h) = (8.0, 6.0);
    let (cols, rows) = (((w + 1.0) / res).round() as usize, ((h + 1.0) / res).round() as usize);
    let mut grid = OccupancyGrid::filled(cols, rows, res, Pose2::new(-0.5, -0.5, 0.0), -1);
    let inside = |x: f64, y: f64| (0.0..=w).contains(&x) && (0.0..=h).contains(&y) && !(x > 5.0 && y > 3.5);
    for iy in 0..rows as i64 {
        for ix in 0..cols as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            let pillar = (x - 2.0).hypot(y - 4.0) < 0.25;
            let boxed = (3.5..=4.3).contains(&x) && (1.0..=1.4).contains(&y);
            if inside(x, y) && !pillar && !boxed {
                grid.set(ix, iy, FREE);
            } else if [(-0.1, 0.0), (0.1, 0.0), (0.0, -0.1), (0.0, 0.1), (0.0, 0.0)].iter().any(|(dx, dy)| inside(x + dx, y + dy)) {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    grid
}

/// A plain walled rectangle `w × h` (two-fold symmetric), as [`l_room`] otherwise.
pub fn rectangle(res: f64, w: f64, h: f64) -> OccupancyGrid {
    let (cols, rows) = (((w + 1.0) / res).round() as usize, ((h + 1.0) / res).round() as usize);
    let mut grid = OccupancyGrid::filled(cols, rows, res, Pose2::new(-0.5, -0.5, 0.0), -1);
    for iy in 0..rows as i64 {
        for ix in 0..cols as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            if (0.0..=w).contains(&x) && (0.0..=h).contains(&y) {
                grid.set(ix, iy, FREE);
            } else if (-0.1..=w + 0.1).contains(&x) && (-0.1..=h + 0.1).contains(&y) {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    grid
}

/// Range from (x, y) along `angle` to the first occupied cell, marched in 1/20-cell steps;
/// `None` beyond `max_range`.
pub fn raycast(grid: &OccupancyGrid, x: f64, y: f64, angle: f64, max_range: f64) -> Option<f64> {
    let step = grid.resolution / 20.0;
    let (dx, dy) = (angle.cos(), angle.sin());
    let mut r = 0.0;
    while r < max_range {
        let (ix, iy) = grid.cell_of(x + r * dx, y + r * dy);
        if grid.get(ix, iy).is_some_and(|v| v > 50) {
            return Some(r);
        }
        r += step;
    }
    None
}

/// Points (in `base`) of a 360-beam, 360° noiseless scan from `pose` (laser at `base`).
pub fn scan_points(grid: &OccupancyGrid, pose: Pose2, max_range: f64) -> Vec<[f64; 2]> {
    (0..360)
        .filter_map(|i| {
            let a = (i as f64).to_radians();
            raycast(grid, pose.x, pose.y, pose.theta + a, max_range).map(|r| [r * a.cos(), r * a.sin()])
        })
        .collect()
}

/// A scenario on `map` (repo-relative) for `sim::dataset`, parsed as if it sat in
/// `configs/scenarios/`.
pub fn scenario(map: &str) -> sim::scenario::Scenario {
    let text = format!(
        "description = \"global localisation test\"\nmap = \"../../{map}\"\nrobot = \"../robot.toml\"\n\
         start = {{ x = 2.0, y = 2.0, theta = 0.0 }}\ngoal = {{ x = 2.0, y = 2.0, theta = 0.0 }}\nseed = 1\n\
         [lidar]\nrange_noise_m = 0.01\nmax_range_m = 5.6\n"
    );
    sim::scenario::Scenario::parse(&repo().join("configs/scenarios/global_test.toml"), &text).unwrap()
}

/// `n` random poses on `map` with their 240° URG scans (1 cm noise, 5.6 m), as `sim dataset` makes
/// them, read back through the CARMEN writer and reader.
pub fn dataset(map: &str, n: usize, seed: u64) -> Vec<(Pose2, LaserScan)> {
    let scenario = scenario(map);
    let options = sim::dataset::DatasetOptions { poses: n, seed, range_noise_m: Some(0.01), max_range_m: Some(5.6) };
    let samples = sim::dataset::generate(&scenario, &options).unwrap();
    let text = sim::dataset::to_log(&scenario, &options, &samples, 5.6);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dataset.clf");
    std::fs::write(&path, text).unwrap();
    scans_with_truth(read_log(&path).unwrap()).into_iter().map(|(scan, truth)| (truth.unwrap(), scan)).collect()
}

pub fn geometry(scan: &LaserScan) -> ScanGeometry {
    ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range }
}

/// The URG-04LX's 240°, 682-beam geometry at 5.6 m.
pub fn urg() -> ScanGeometry {
    ScanGeometry { start_angle: -120f64.to_radians(), angle_increment: 240f64.to_radians() / 681.0, max_range: 5.6 }
}

/// A noiseless URG scan of `grid` from `truth` (`map_from_base`, the laser where robot.toml
/// mounts it): 0 ("no return") beyond 5.6 m.
pub fn scan(grid: &OccupancyGrid, truth: Pose2) -> Vec<f64> {
    let laser = truth.compose(&robot_config().laser.base_from_laser());
    let g = urg();
    (0..682).map(|i| raycast(grid, laser.x, laser.y, laser.theta + g.angle(i), 5.6).unwrap_or(0.0)).collect()
}

/// Hall side (m).
pub const HALL_M: f64 = 28.0;

/// A walled `HALL_M` square hall (5 cm cells), free inside but for the rectangles `(x0, y0, x1, y1)` (m).
pub fn hall(objects: &[(f64, f64, f64, f64)]) -> OccupancyGrid {
    let res = 0.05;
    let cells = ((HALL_M + 1.0) / res).round() as usize;
    let mut grid = OccupancyGrid::filled(cells, cells, res, Pose2::new(-0.5, -0.5, 0.0), -1);
    for iy in 0..cells as i64 {
        for ix in 0..cells as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            let inside = (0.0..=HALL_M).contains(&x) && (0.0..=HALL_M).contains(&y);
            let wall = (-0.1..=HALL_M + 0.1).contains(&x) && (-0.1..=HALL_M + 0.1).contains(&y);
            let object = objects.iter().any(|&(x0, y0, x1, y1)| (x0..=x1).contains(&x) && (y0..=y1).contains(&y));
            if inside && !object {
                grid.set(ix, iy, FREE);
            } else if wall || object {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    grid
}

/// The rectangles of [`hall`] for an L-shaped shelf (arms 0.6 m along x and 0.3 m
/// along y, 10 cm thick) with its corner at each of `corners`, and a 20 cm post 3.2 m beside it
/// (the L alone pins its own pose, not the heading about it: the gate found the pose
/// "uncertain, 0.56°").
pub fn shelves(corners: &[(f64, f64)]) -> Vec<(f64, f64, f64, f64)> {
    corners.iter().flat_map(|&(x, y)| [(x, y, x + 0.6, y + 0.1), (x, y, x + 0.1, y + 0.3), (x - 0.5, y + 3.1, x - 0.3, y + 3.3)]).collect()
}
