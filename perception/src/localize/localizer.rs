//! The per-scan localisation against the map, thesis §6 steps 1 and 3–7 in order. The caller owns
//! time and I/O; this keeps only the previous filtered scan, which the obstacle filter needs.

use shared_types::config::perception::{Filters, Icp, Obstacles};
use shared_types::config::PerceptionConfig;
use shared_types::Pose2;

use super::points::is_valid_range;
use super::{extract_obstacles, icp, median_filter, reduction_filter, scan_to_points, unknown_object_filter};
use super::{Cloud, IcpResult, LocalizeError, Metric, ScanGeometry};

/// Below this fraction of points kept by the unknown-object filter the guess is distrusted.
const MIN_KEPT_FRACTION: f64 = 0.5;

/// A match with fewer inliers than this (or rejected) is tried again from turned guesses; a
/// correct match in a known room has nearly all points within the final limit.
const RETRY_BELOW_INLIER_RATIO: f64 = 0.9;
/// The turn of the retried guesses (rad): half the 15° a bad odometry guess can be off.
const RETRY_TURN_RAD: f64 = 0.13;

/// Accepted beats rejected, then more inliers, then lower RMS.
fn better(a: &IcpResult, b: &IcpResult) -> bool {
    (a.accepted, a.inlier_ratio, -a.rms_m) > (b.accepted, b.inlier_ratio, -b.rms_m)
}

/// The parts of `perception.toml` localisation uses.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizeParams {
    /// `[filters]`.
    pub filters: Filters,
    /// `[obstacles]`.
    pub obstacles: Obstacles,
    /// `[icp]`.
    pub icp: Icp,
    /// ICP correspondence metric (not in the config file: [`Metric::PointToLine`] unless a
    /// benchmark compares).
    pub metric: Metric,
}

impl From<&PerceptionConfig> for LocalizeParams {
    fn from(config: &PerceptionConfig) -> LocalizeParams {
        LocalizeParams { filters: config.filters.clone(), obstacles: config.obstacles.clone(), icp: config.icp.clone(), metric: Metric::default() }
    }
}

/// What one scan gave.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOutcome {
    /// Median- and reduction-filtered points, in `base`.
    pub points_in_base: Vec<[f64; 2]>,
    /// The points that went into ICP (unknown objects removed), in `base`.
    pub matched_in_base: Vec<[f64; 2]>,
    /// The match; `None` when fewer than 3 points were left to match.
    pub icp: Option<IcpResult>,
    /// `map_from_base`: the match when accepted, otherwise the guess.
    pub pose_in_map: Pose2,
    /// The match was accepted (a pose fix may be sent).
    pub localized: bool,
    /// Points farther than the extraction distance from the map, placed by `pose_in_map`, in `map`.
    pub obstacles_in_map: Vec<[f64; 2]>,
}

/// Filtered ranges → points in `base`: median over beams, polar → Cartesian, reduction.
pub fn filtered_points(ranges: &[f64], geometry: &ScanGeometry, base_from_laser: &Pose2, filters: &Filters) -> Result<Vec<[f64; 2]>, LocalizeError> {
    geometry.check()?;
    let smoothed = median_filter(ranges, filters.median_window, |r| is_valid_range(r, geometry, filters));
    let points = scan_to_points(&smoothed, geometry, base_from_laser, filters);
    Ok(reduction_filter(&points, filters.reduction_radius_m))
}

/// Localisation against one map.
#[derive(Debug)]
pub struct Localizer {
    map: Cloud,
    params: LocalizeParams,
    base_from_laser: Pose2,
    previous_in_map: Option<Cloud>,
}

impl Localizer {
    /// A localiser on `map` (see [`super::map_cloud()`]) for a laser mounted at `base_from_laser`.
    pub fn new(map: Cloud, params: LocalizeParams, base_from_laser: Pose2) -> Localizer {
        Localizer { map, params, base_from_laser, previous_in_map: None }
    }

    /// The map cloud.
    pub fn map(&self) -> &Cloud {
        &self.map
    }

    /// Forgets the previous scan (after a relocalisation or a long pause: the next scan is
    /// filtered against the map alone).
    pub fn forget_previous(&mut self) {
        self.previous_in_map = None;
    }

    /// ICP from the guess; when that match is doubtful, also from the guess turned by
    /// ±[`RETRY_TURN_RAD`], keeping the best. A heading error moves far walls out of the first
    /// correspondence limit and ICP then settles on the near walls' nearest local minimum; a
    /// start nearer the true heading sees the whole room.
    fn match_with_retries(&self, points: &[[f64; 2]], guess: Pose2) -> IcpResult {
        let attempt = |turn: f64| icp(points, &self.map, Pose2::new(guess.x, guess.y, guess.theta + turn), &self.params.icp, self.params.metric);
        let first = attempt(0.0);
        if first.accepted && first.inlier_ratio >= RETRY_BELOW_INLIER_RATIO {
            return first;
        }
        [RETRY_TURN_RAD, -RETRY_TURN_RAD].into_iter().map(attempt).fold(first, |best, r| if better(&r, &best) { r } else { best })
    }

    /// One scan: `ranges` (m, raw, error codes included) with their `geometry`, and the initial
    /// guess `map_from_base` (the model pose at the scan's time).
    pub fn process(&mut self, ranges: &[f64], geometry: &ScanGeometry, guess: Pose2) -> Result<ScanOutcome, LocalizeError> {
        if !guess.is_finite() {
            return Err(LocalizeError::BadScan(format!("non-finite initial guess {guess:?}")));
        }
        let points_in_base = filtered_points(ranges, geometry, &self.base_from_laser, &self.params.filters)?;
        let mut matched_in_base =
            unknown_object_filter(&points_in_base, &guess, self.previous_in_map.as_ref(), &self.map, &self.params.obstacles);
        // When the filter calls most of the scan unknown, the guess is far more likely off than
        // the room new (0.3 m and 15° move a wall 3 m away by 0.8 m): match every point and let
        // ICP's shrinking correspondence limit drop the objects instead.
        if (matched_in_base.len() as f64) < MIN_KEPT_FRACTION * points_in_base.len() as f64 {
            matched_in_base.clone_from(&points_in_base);
        }
        let icp = (matched_in_base.len() >= 3).then(|| self.match_with_retries(&matched_in_base, guess));
        let localized = icp.is_some_and(|r| r.accepted);
        let pose_in_map = match icp {
            Some(r) if r.accepted => r.pose,
            _ => guess,
        };
        let obstacles_in_map = extract_obstacles(&points_in_base, &pose_in_map, &self.map, self.params.obstacles.extraction_distance_m);
        if localized {
            let placed = matched_in_base
                .iter()
                .map(|p| {
                    let (x, y) = pose_in_map.transform_point(p[0], p[1]);
                    [x, y]
                })
                .collect();
            self.previous_in_map = Some(Cloud::without_normals(placed, "previous scan")?);
        }
        Ok(ScanOutcome { points_in_base, matched_in_base, icp, pose_in_map, localized, obstacles_in_map })
    }
}
