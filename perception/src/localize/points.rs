//! Scan to points, thesis §6 steps 1 and 3: error codes dropped, polar → Cartesian through the
//! laser mount, self-hits near the sensor removed.

use shared_types::config::perception::Filters;
use shared_types::Pose2;

use super::{LocalizeError, DMIN_M};

/// Beam angles of a scan, in the laser frame (rad), and the sensor's own range limit (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanGeometry {
    /// Angle of beam 0.
    pub start_angle: f64,
    /// Angle between beams.
    pub angle_increment: f64,
    /// A reading at or beyond this is "no return" (0: the log does not say).
    pub max_range: f64,
}

impl ScanGeometry {
    /// Angle of beam `i` in the laser frame.
    pub fn angle(&self, i: usize) -> f64 {
        self.start_angle + i as f64 * self.angle_increment
    }

    /// Rejects non-finite angles, so a bad log line cannot turn into NaN points.
    pub fn check(&self) -> Result<(), LocalizeError> {
        if !(self.start_angle.is_finite() && self.angle_increment.is_finite() && self.max_range.is_finite()) {
            return Err(LocalizeError::BadScan(format!("non-finite geometry {self:?}")));
        }
        Ok(())
    }
}

/// True for a range that is a distance the filters may use: not an error code (< DMIN), within
/// the configured and the sensor's range.
pub fn is_valid_range(range: f64, geometry: &ScanGeometry, filters: &Filters) -> bool {
    range >= DMIN_M && range <= filters.max_range_m && (geometry.max_range <= 0.0 || range < geometry.max_range)
}

/// Points in `base` (m), in beam order. Self-hits are ranges within `self_hit_radius_m` of the
/// sensor (thesis §6 step 3: ±50 mm).
pub fn scan_to_points(ranges: &[f64], geometry: &ScanGeometry, base_from_laser: &Pose2, filters: &Filters) -> Vec<[f64; 2]> {
    let mut points = Vec::with_capacity(ranges.len());
    for (i, &r) in ranges.iter().enumerate() {
        if !is_valid_range(r, geometry, filters) || r < filters.self_hit_radius_m {
            continue;
        }
        let (s, c) = geometry.angle(i).sin_cos();
        let (x, y) = base_from_laser.transform_point(r * c, r * s);
        points.push([x, y]);
    }
    points
}
