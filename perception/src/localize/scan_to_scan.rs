//! Scan-to-scan matching on the same ICP (for map building and for logs without a map): each
//! scan is registered to the previous one, whose points get their own k-d tree.

use shared_types::Pose2;

use super::localizer::{filtered_points, LocalizeParams};
use super::{icp, Cloud, IcpResult, LocalizeError, ScanGeometry};

/// One step of the odometer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanToScanStep {
    /// Accumulated `start_from_base` after this scan.
    pub pose: Pose2,
    /// `previous_from_current` used: the match when accepted, otherwise the guess.
    pub motion: Pose2,
    /// The match; `None` for the first scan or when a scan had fewer than 3 points.
    pub icp: Option<IcpResult>,
}

/// Chains scan-to-scan matches into a trajectory.
#[derive(Debug)]
pub struct ScanOdometer {
    params: LocalizeParams,
    base_from_laser: Pose2,
    previous: Option<Cloud>,
    started: bool,
    pose: Pose2,
}

impl ScanOdometer {
    /// Starts at `start` (`start_from_base` of the first scan; usually identity).
    pub fn new(params: LocalizeParams, base_from_laser: Pose2, start: Pose2) -> ScanOdometer {
        ScanOdometer { params, base_from_laser, previous: None, started: false, pose: start }
    }

    /// Registers the next scan; `guess` is `previous_from_current`, e.g. from wheel odometry.
    pub fn step(&mut self, ranges: &[f64], geometry: &ScanGeometry, guess: Pose2) -> Result<ScanToScanStep, LocalizeError> {
        if !guess.is_finite() {
            return Err(LocalizeError::BadScan(format!("non-finite motion guess {guess:?}")));
        }
        let points = filtered_points(ranges, geometry, &self.base_from_laser, &self.params.filters)?;
        let icp = match &self.previous {
            Some(previous) if points.len() >= 3 => Some(icp(&points, previous, guess, &self.params.icp, self.params.metric)),
            _ => None,
        };
        let motion = match icp {
            _ if !self.started => Pose2::default(),
            Some(r) if r.accepted => r.pose,
            _ => guess,
        };
        self.started = true;
        self.pose = self.pose.compose(&motion);
        // A scan with no points leaves nothing to match the next one to; the next step then
        // falls back to its guess.
        self.previous = Cloud::new(points, "previous scan").ok();
        Ok(ScanToScanStep { pose: self.pose, motion, icp })
    }
}
