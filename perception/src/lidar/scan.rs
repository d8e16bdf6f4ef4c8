//! One scan as the driver delivers it.

use shared_types::Stamp;

/// Steps of the URG-04LX (0…768).
pub const MAX_BEAMS: usize = 769;

/// A scan: ranges as sent (mm; values below DMIN = 20 are the sensor's error codes), the sensor
/// timestamp and host `CLOCK_MONOTONIC` stamps.
#[derive(Debug, Clone, PartialEq)]
pub struct LidarScan {
    /// Scans delivered before this one since the driver started.
    pub seq: u64,
    /// The sensor's raw 24-bit ms timestamp (at step 0).
    pub sensor_ms: u32,
    /// The sensor timestamp unwrapped (ms since its clock started, wraps counted).
    pub sensor_ms_unwrapped: u64,
    /// Host time of the first measured step (`first_step`): sensor time of step 0 mapped to the
    /// host, plus first_step step periods (hokuyo_node does the same, scip2.md §4).
    pub scan_stamp: Stamp,
    /// Host time the reply was read complete.
    pub received_stamp: Stamp,
    /// First step.
    pub first_step: u16,
    /// Steps per value.
    pub cluster: u16,
    /// Time between steps (s): 60 / (rpm · ARES) = 97.66 µs on the URG-04LX.
    pub step_period_s: f64,
    /// Angle of one step (rad): 2π / ARES.
    pub step_angle_rad: f64,
    /// The step straight ahead (AFRT).
    pub front_step: u16,
    /// Ranges (mm) in step order; valid entries are `ranges_mm[..len]`.
    pub ranges_mm: [u16; MAX_BEAMS],
    /// Number of values.
    pub len: usize,
}

impl LidarScan {
    /// An empty scan.
    pub fn empty() -> LidarScan {
        LidarScan {
            seq: 0,
            sensor_ms: 0,
            sensor_ms_unwrapped: 0,
            scan_stamp: Stamp::ZERO,
            received_stamp: Stamp::ZERO,
            first_step: 0,
            cluster: 1,
            step_period_s: 0.0,
            step_angle_rad: 0.0,
            front_step: 384,
            ranges_mm: [0; MAX_BEAMS],
            len: 0,
        }
    }

    /// The ranges (mm).
    pub fn ranges(&self) -> &[u16] {
        &self.ranges_mm[..self.len.min(MAX_BEAMS)]
    }

    /// Host time beam `i` was measured: `scan_stamp + i · cluster · step period` (97.66 µs per
    /// step; the first step of a cluster).
    pub fn beam_stamp(&self, i: usize) -> Stamp {
        self.scan_stamp.add_secs_f64(i as f64 * f64::from(self.cluster) * self.step_period_s)
    }

    /// Angle of beam `i` in the laser frame (rad, counter-clockwise, 0 ahead; REP 103), at the
    /// centre of its cluster.
    pub fn beam_angle(&self, i: usize) -> f64 {
        let step = f64::from(self.first_step) + (i as f64 + 0.5) * f64::from(self.cluster) - 0.5;
        (step - f64::from(self.front_step)) * self.step_angle_rad
    }

    /// Angle of the first beam (rad), for `ScanRecord::angle_min`.
    pub fn angle_min(&self) -> f64 {
        self.beam_angle(0)
    }

    /// Angle between beams (rad), for `ScanRecord::angle_increment`.
    pub fn angle_increment(&self) -> f64 {
        f64::from(self.cluster) * self.step_angle_rad
    }

    /// Values below 20 mm (error codes).
    pub fn error_count(&self) -> usize {
        self.ranges().iter().filter(|&&r| r < 20).count()
    }
}
