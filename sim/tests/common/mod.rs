//! Helpers shared by the sim tests: synthetic worlds and the repository's files.
#![allow(dead_code)]

use std::path::PathBuf;

use shared_types::config::robot::Geometry;
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;
use sim::world::{Obstacle, Shape, World};

/// The thesis body (robot.toml).
pub fn geometry() -> Geometry {
    Geometry { track_m: 0.37, width_m: 0.45, length_m: 0.43, footprint_center_x_m: 0.0 }
}

/// A free 10 m × 10 m grid at 1 cm with its origin at (−5, −5), plus `walls` as occupied boxes.
pub fn grid(walls: &[(f64, f64, f64, f64)]) -> OccupancyGrid {
    let mut g = OccupancyGrid::filled(1000, 1000, 0.01, Pose2::new(-5.0, -5.0, 0.0), FREE);
    for &(x0, y0, x1, y1) in walls {
        for iy in 0..1000 {
            for ix in 0..1000 {
                let (x, y) = g.cell_center(ix, iy);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    g.set(ix, iy, OCCUPIED);
                }
            }
        }
    }
    g
}

/// A world of `walls` and `obstacles`.
pub fn world(walls: &[(f64, f64, f64, f64)], obstacles: Vec<Obstacle>) -> World {
    World::new(grid(walls), obstacles, &geometry())
}

/// A static obstacle present from t = 0.
pub fn fixed(name: &str, shape: Shape, x: f64, y: f64) -> Obstacle {
    Obstacle { name: name.into(), shape, waypoints: vec![(0.0, x, y)], appear_s: 0.0, disappear_s: f64::INFINITY }
}

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}
