//! Occupancy-grid maps in ROS map_server format (YAML + PGM), read and written.
//!
//! Cell values follow ROS `nav_msgs/OccupancyGrid`: 0 free, 100 occupied, −1 unknown, 1…99
//! (scale mode) a probability. Row 0 is the *bottom* row of the image (map_server flips rows), so
//! cell (ix, iy) has its lower-left corner at `origin ∘ (ix·res, iy·res)`.

mod pgm;
mod yaml;

use std::path::{Path, PathBuf};

pub use pgm::{read_pgm, write_pgm, Pgm};
pub use yaml::{load_map, save_map, MapMeta, MapMode};

use crate::Pose2;

/// Cell value of a free cell.
pub const FREE: i8 = 0;
/// Cell value of an occupied cell.
pub const OCCUPIED: i8 = 100;
/// Cell value of an unknown cell.
pub const UNKNOWN: i8 = -1;

/// A map that cannot be read or written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {reason}", file.display())]
pub struct MapError {
    /// The YAML or PGM file at fault.
    pub file: PathBuf,
    /// What is wrong (names the field, offset or value).
    pub reason: String,
}

impl MapError {
    pub(crate) fn new(file: &Path, reason: impl Into<String>) -> MapError {
        MapError { file: file.to_path_buf(), reason: reason.into() }
    }
}

/// A 2-D occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell edge length, metres.
    pub resolution: f64,
    /// Pose of the lower-left corner of cell (0, 0) in `map`.
    pub origin: Pose2,
    /// `width × height` values, row-major from the bottom row.
    pub cells: Vec<i8>,
}

impl OccupancyGrid {
    /// A grid of `width × height` cells, all `value`.
    pub fn filled(width: usize, height: usize, resolution: f64, origin: Pose2, value: i8) -> OccupancyGrid {
        OccupancyGrid { width, height, resolution, origin, cells: vec![value; width * height] }
    }

    /// Index of cell (ix, iy) in `cells`.
    pub fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.width + ix
    }

    /// Value of cell (ix, iy); `None` off the grid.
    pub fn get(&self, ix: i64, iy: i64) -> Option<i8> {
        if ix < 0 || iy < 0 || ix as usize >= self.width || iy as usize >= self.height {
            return None;
        }
        Some(self.cells[self.index(ix as usize, iy as usize)])
    }

    /// Sets cell (ix, iy); ignored off the grid.
    pub fn set(&mut self, ix: i64, iy: i64, value: i8) {
        if ix >= 0 && iy >= 0 && (ix as usize) < self.width && (iy as usize) < self.height {
            let i = self.index(ix as usize, iy as usize);
            self.cells[i] = value;
        }
    }

    /// Centre of cell (ix, iy) in `map`.
    pub fn cell_center(&self, ix: i64, iy: i64) -> (f64, f64) {
        self.origin.transform_point((ix as f64 + 0.5) * self.resolution, (iy as f64 + 0.5) * self.resolution)
    }

    /// The cell containing the `map` point (x, y), which may lie off the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        let (gx, gy) = self.origin.inverse().transform_point(x, y);
        ((gx / self.resolution).floor() as i64, (gy / self.resolution).floor() as i64)
    }

    /// True when (x, y) lies on the grid.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (ix, iy) = self.cell_of(x, y);
        self.get(ix, iy).is_some()
    }

    /// Counts of (free, occupied, unknown) cells; scale-mode values 1…99 count as neither.
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut counts = (0, 0, 0);
        for &c in &self.cells {
            match c {
                FREE => counts.0 += 1,
                OCCUPIED => counts.1 += 1,
                UNKNOWN => counts.2 += 1,
                _ => {}
            }
        }
        counts
    }

    /// Width and height in metres.
    pub fn size_m(&self) -> (f64, f64) {
        (self.width as f64 * self.resolution, self.height as f64 * self.resolution)
    }
}
