//! The grid a scan is scored against. Cartographer scores against a probability grid; a
//! map_server map is trinary, so the score of a point is a likelihood field instead (Thrun,
//! Burgard, Fox, "Probabilistic Robotics", §6.4): `exp(−d² / 2σ²)` of the distance d to the
//! nearest wall, which rewards a point near a wall as the matcher's refinement does. Unknown
//! cells score like free ones (no wall evidence) and the robot may not stand on them.

use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use super::CorrelativeError;
use crate::plan::{squared_edt, EdtScratch, FAR};

/// The likelihood of a point exactly on a wall.
pub const MAX_VALUE: u8 = u8::MAX;

/// How a map becomes a [`MatchGrid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// Cell size of the search (m); a finer map is coarsened by an integer factor to about this
    /// (a 1 cm map searched at 1 cm would need 25× the candidates of 5 cm for the same room).
    pub resolution_m: f64,
    /// σ of the likelihood (m).
    pub sigma_m: f64,
}

impl Default for GridParams {
    /// 5 cm cells, σ = 5 cm: the URG's ±3 cm accuracy band plus the half-cell quantisation.
    fn default() -> GridParams {
        GridParams { resolution_m: 0.05, sigma_m: 0.05 }
    }
}

/// Likelihood and standing space per cell, in the frame of an [`OccupancyGrid`].
#[derive(Debug, Clone, PartialEq)]
pub struct MatchGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    values: Vec<u8>,
    free: Vec<bool>,
}

impl MatchGrid {
    /// A grid from raw parts (row-major from the bottom row, as [`OccupancyGrid`]): `values` the
    /// likelihood 0…255 per cell, `free` where the robot may stand. Map building passes its
    /// submaps' probabilities this way.
    pub fn from_parts(width: usize, height: usize, resolution: f64, origin: Pose2, values: Vec<u8>, free: Vec<bool>) -> Result<MatchGrid, CorrelativeError> {
        if values.len() != width * height || free.len() != width * height {
            return Err(CorrelativeError::BadGrid { width, height, values: values.len(), free: free.len() });
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(CorrelativeError::BadParameter { name: "resolution", reason: format!("{resolution} is not a positive cell size") });
        }
        if !origin.is_finite() {
            return Err(CorrelativeError::NonFinite { what: "grid origin" });
        }
        if !values.iter().any(|&v| v > 0) {
            return Err(CorrelativeError::NoWalls);
        }
        if !free.iter().any(|&f| f) {
            return Err(CorrelativeError::NoFreeSpace);
        }
        Ok(MatchGrid { width, height, resolution, origin, values, free })
    }

    /// The likelihood field of a map_server map, coarsened to about `params.resolution_m`:
    /// a coarse cell is a wall when any of its fine cells is occupied, and standing space when
    /// any is free.
    pub fn from_occupancy(map: &OccupancyGrid, params: &GridParams) -> Result<MatchGrid, CorrelativeError> {
        if !(params.resolution_m.is_finite() && params.resolution_m > 0.0) {
            return Err(CorrelativeError::BadParameter { name: "resolution_m", reason: format!("{} is not a positive cell size", params.resolution_m) });
        }
        if !(params.sigma_m.is_finite() && params.sigma_m > 0.0) {
            return Err(CorrelativeError::BadParameter { name: "sigma_m", reason: format!("{} is not a positive length", params.sigma_m) });
        }
        let factor = ((params.resolution_m / map.resolution).round() as usize).max(1);
        let (width, height) = (map.width.div_ceil(factor), map.height.div_ceil(factor));
        let resolution = map.resolution * factor as f64;
        let mut wall = vec![false; width * height];
        let mut free = vec![false; width * height];
        for iy in 0..map.height {
            for ix in 0..map.width {
                let value = map.cells[map.index(ix, iy)];
                let coarse = (iy / factor) * width + ix / factor;
                wall[coarse] |= value > 50;
                free[coarse] |= (0..50).contains(&value);
            }
        }
        if !wall.iter().any(|&w| w) {
            return Err(CorrelativeError::NoWalls);
        }
        // A cell that holds a wall is not standing space, whatever else it holds.
        for (f, &w) in free.iter_mut().zip(&wall) {
            *f &= !w;
        }
        let sigma_cells = params.sigma_m / resolution;
        let cap = (3.0 * sigma_cells).ceil() as u32 + 1;
        let (mut squared, mut scratch) = (Vec::new(), EdtScratch::default());
        squared_edt(width, height, |i| wall[i], false, cap, &mut squared, &mut scratch);
        let values = squared
            .iter()
            .map(|&d2| {
                if d2 == FAR {
                    return 0;
                }
                let likelihood = (-(d2 as f64) / (2.0 * sigma_cells * sigma_cells)).exp();
                (likelihood * f64::from(MAX_VALUE)).round() as u8
            })
            .collect();
        MatchGrid::from_parts(width, height, resolution, map.origin, values, free)
    }

    /// Cells per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Cell size (m).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Pose of the lower-left corner of cell (0, 0) in `map`.
    pub fn origin(&self) -> Pose2 {
        self.origin
    }

    /// Likelihood of cell (ix, iy); 0 off the grid.
    pub fn value(&self, ix: i64, iy: i64) -> u8 {
        self.index(ix, iy).map_or(0, |i| self.values[i])
    }

    /// True when the robot may stand in cell (ix, iy).
    pub fn is_free(&self, ix: i64, iy: i64) -> bool {
        self.index(ix, iy).is_some_and(|i| self.free[i])
    }

    /// The cell holding the `map` point (x, y) (may lie off the grid).
    pub fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        let (gx, gy) = self.origin.inverse().transform_point(x, y);
        ((gx / self.resolution).floor() as i64, (gy / self.resolution).floor() as i64)
    }

    /// Centre of cell (ix, iy) in `map`.
    pub fn cell_center(&self, ix: i64, iy: i64) -> (f64, f64) {
        self.origin.transform_point((ix as f64 + 0.5) * self.resolution, (iy as f64 + 0.5) * self.resolution)
    }

    pub(super) fn values(&self) -> &[u8] {
        &self.values
    }

    pub(super) fn free(&self) -> &[bool] {
        &self.free
    }

    fn index(&self, ix: i64, iy: i64) -> Option<usize> {
        if ix < 0 || iy < 0 || ix as usize >= self.width || iy as usize >= self.height {
            return None;
        }
        Some(iy as usize * self.width + ix as usize)
    }
}
