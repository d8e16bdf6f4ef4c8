//! The map_server YAML (`image`, `resolution`, `origin`, `negate`, `occupied_thresh`,
//! `free_thresh`, `mode`) and the pixel → cell rule of ROS map_server / nav2 map_io:
//! occupancy = negate ? p/max : 1 − p/max; above `occupied_thresh` occupied, below `free_thresh`
//! free, else unknown (trinary) or a scaled probability (scale); raw keeps the pixel value.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{read_pgm, write_pgm, MapError, OccupancyGrid, Pgm, FREE, OCCUPIED, UNKNOWN};
use crate::Pose2;

/// How pixels become cell values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MapMode {
    /// Free / occupied / unknown (map_server's default).
    #[default]
    Trinary,
    /// Free / occupied / a probability 1…99 in between.
    Scale,
    /// The pixel value itself.
    Raw,
}

/// The YAML file's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapMeta {
    /// The image, relative to the YAML file.
    pub image: PathBuf,
    /// Metres per cell.
    pub resolution: f64,
    /// [x, y, yaw] of the lower-left pixel in `map`.
    pub origin: [f64; 3],
    /// Swap black and white.
    pub negate: u8,
    /// Occupancy above this is occupied.
    pub occupied_thresh: f64,
    /// Occupancy below this is free.
    pub free_thresh: f64,
    /// Pixel interpretation.
    #[serde(default)]
    pub mode: MapMode,
}

impl MapMeta {
    fn check(&self, yaml: &Path) -> Result<(), MapError> {
        let bad = |reason: String| Err(MapError::new(yaml, reason));
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return bad(format!("field `resolution`: must be a positive number of metres per cell, got {}", self.resolution));
        }
        if self.origin.iter().any(|v| !v.is_finite()) {
            return bad(format!("field `origin`: must be three finite numbers [x, y, yaw], got {:?}", self.origin));
        }
        if self.negate > 1 {
            return bad(format!("field `negate`: must be 0 or 1, got {}", self.negate));
        }
        for (name, v) in [("occupied_thresh", self.occupied_thresh), ("free_thresh", self.free_thresh)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("field `{name}`: must be in [0, 1], got {v}"));
            }
        }
        if self.free_thresh > self.occupied_thresh {
            return bad(format!(
                "field `free_thresh`: {} is above occupied_thresh {}",
                self.free_thresh, self.occupied_thresh
            ));
        }
        Ok(())
    }
}

/// Loads a map_server map: the YAML, then its image.
pub fn load_map(yaml: &Path) -> Result<(MapMeta, OccupancyGrid), MapError> {
    let text = std::fs::read_to_string(yaml).map_err(|e| MapError::new(yaml, format!("cannot read: {e}")))?;
    let meta: MapMeta = serde_yaml_ng::from_str(&text).map_err(|e| MapError::new(yaml, format!("malformed map YAML: {e}")))?;
    meta.check(yaml)?;
    let image = yaml.parent().unwrap_or(Path::new(".")).join(&meta.image);
    let pgm = read_pgm(&image)?;
    let grid = grid_from_pgm(&meta, &pgm);
    Ok((meta, grid))
}

fn grid_from_pgm(meta: &MapMeta, pgm: &Pgm) -> OccupancyGrid {
    let max = pgm.max_value as f64;
    let mut cells = Vec::with_capacity(pgm.pixels.len());
    // map_server flips rows: the image's last row is the map's row 0.
    for row in pgm.pixels.chunks(pgm.width).rev() {
        for &p in row {
            let shade = p as f64 / max;
            let occupancy = if meta.negate == 1 { shade } else { 1.0 - shade };
            let cell = match meta.mode {
                MapMode::Raw => p as i8,
                _ if occupancy > meta.occupied_thresh => OCCUPIED,
                _ if occupancy < meta.free_thresh => FREE,
                MapMode::Trinary => UNKNOWN,
                MapMode::Scale => {
                    let ratio = (occupancy - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh);
                    (1.0 + 98.0 * ratio).round() as i8
                }
            };
            cells.push(cell);
        }
    }
    OccupancyGrid {
        width: pgm.width,
        height: pgm.height,
        resolution: meta.resolution,
        origin: Pose2::new(meta.origin[0], meta.origin[1], meta.origin[2]),
        cells,
    }
}

/// Saves `grid` as `<yaml>` + a P5 image beside it (named after the YAML), trinary, with the
/// pixel values and thresholds ROS map_saver uses (free 254, occupied 0, unknown 205;
/// 0.65 / 0.196). Scale values ≥ 65 are saved occupied, ≤ 19 free, others unknown, as map_saver does.
pub fn save_map(yaml: &Path, grid: &OccupancyGrid) -> Result<MapMeta, MapError> {
    let image_name = yaml.with_extension("pgm");
    let image_file = image_name.file_name().map(PathBuf::from).ok_or_else(|| MapError::new(yaml, "YAML path has no file name"))?;
    let mut pixels = Vec::with_capacity(grid.cells.len());
    for row in grid.cells.chunks(grid.width).rev() {
        pixels.extend(row.iter().map(|&c| match c {
            FREE..=19 => 254u8,
            65..=OCCUPIED => 0,
            _ => 205,
        }));
    }
    write_pgm(&image_name, &Pgm { width: grid.width, height: grid.height, max_value: 255, pixels })?;
    let meta = MapMeta {
        image: image_file,
        resolution: grid.resolution,
        origin: [grid.origin.x, grid.origin.y, grid.origin.theta],
        negate: 0,
        occupied_thresh: 0.65,
        free_thresh: 0.196,
        mode: MapMode::Trinary,
    };
    let text = serde_yaml_ng::to_string(&meta).map_err(|e| MapError::new(yaml, format!("cannot encode YAML: {e}")))?;
    std::fs::write(yaml, text).map_err(|e| MapError::new(yaml, format!("cannot write: {e}")))?;
    Ok(meta)
}
