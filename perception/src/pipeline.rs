//! The per-scan pipeline of the perception process, in thesis order (§6–§7): too-close check on
//! the raw ranges → filters → unknown-obstacle filter → ICP → obstacle points → replanning.
//! Plain data in (ranges, the model pose at the scan's stamp, the robot's path index), plain data
//! out; the process file (`cli::run`) does the I/O. `perception replay` runs the same code.

use std::time::Instant;

use shared_types::channels::safety::NoPathReason;
use shared_types::channels::TimedPath;
use shared_types::config::{PerceptionConfig, RobotConfig};
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

use crate::global::{GlobalLocalizer, GlobalParams};
use crate::localize::{map_cloud, FewPointProof, IcpResult, LocalizeError, LocalizeParams, Localizer, ScanGeometry, TooCloseVerdict, TooCloseZone};
use crate::plan::{Decision, PlanError, PlanSettings, Replanner};
use crate::track_deskew::{deskewed_points, mid_sweep_s, SweepMotion};

/// One scan as the pipeline needs it.
#[derive(Debug, Clone, Copy)]
pub struct ScanInput<'a> {
    /// Ranges in mm as the sensor sent them (values below 20 are error codes).
    pub ranges_mm: &'a [u16],
    /// Beam angles.
    pub geometry: ScanGeometry,
    /// Host time of the scan's first measured step.
    pub scan_stamp: Stamp,
    /// ICP initial guess: the model pose at `scan_stamp` (`map_from_base`).
    pub guess: Pose2,
    /// The robot's index on the path in force (from rt-loop's status).
    pub path_index: usize,
}

/// What one scan gave.
#[derive(Debug, Clone, Default)]
pub struct ScanResult {
    /// The too-close verdict (thesis §6 step 2).
    pub too_close: Option<TooCloseVerdict>,
    /// The match, when one was attempted.
    pub icp: Option<IcpResult>,
    /// Accepted match: the pose to publish as a fix.
    pub pose_fix: Option<Pose2>,
    /// Why there is no fix, when a match was attempted and missed the gate.
    pub miss: Option<crate::localize::Miss>,
    /// The pose the scan was placed with (fix or guess).
    pub pose_in_map: Pose2,
    /// Filtered points, in `map` by `pose_in_map`.
    pub points_in_map: Vec<[f64; 2]>,
    /// Unknown-object points in `map` (thesis §6 step 7).
    pub obstacles_in_map: Vec<[f64; 2]>,
    /// A new plan was written into the pipeline's path this scan.
    pub new_plan: bool,
    /// The planner has no path to the goal (kept the old one, or has none).
    pub no_path: bool,
    /// Why, when `no_path`.
    pub no_path_reason: Option<NoPath>,
    /// An obstacle lies on the path ahead.
    pub obstacle_on_path: bool,
    /// Scan filters (points, median, reduction) time (ns).
    pub filter_ns: u64,
    /// Obstacle filter + ICP time (ns), every candidate of the first-match search included.
    pub icp_ns: u64,
    /// Replanning time (ns).
    pub plan_ns: u64,
    /// Why the scan could not be used, if it could not.
    pub error: Option<String>,
}

/// Why the planner has no path this scan.
#[derive(Debug, Clone, PartialEq)]
pub struct NoPath {
    /// The reason, as carried on `robot/safety`.
    pub reason: NoPathReason,
    /// With [`NoPathReason::BlockedByObstacles`]: an obstacle point closing the way (`map`, m).
    pub at: Option<[f64; 2]>,
    /// The planner's own message (empty when not localised).
    pub detail: String,
}

/// Offsets tried around the operator's pose when the first match fails (thesis §8: the scan
/// must start close to the truth; a bounded search widens "close").
const SEARCH_OFFSETS_M: [f64; 3] = [0.0, 0.15, 0.3];
const SEARCH_TURNS_RAD: [f64; 5] = [0.0, -0.2, 0.2, -0.4, 0.4];

/// The state kept between scans.
pub struct Pipeline {
    localizer: Localizer,
    replanner: Replanner,
    robot: RobotConfig,
    config: PerceptionConfig,
    zone: Option<(ScanGeometry, usize, TooCloseZone)>,
    path: Box<TimedPath>,
    goal: Option<Pose2>,
    localized_once: bool,
    ranges_m: Vec<f64>,
    /// The velocity the tracking scans are de-skewed with (crate::track_deskew).
    motion: SweepMotion,
}

impl Pipeline {
    /// A pipeline on `grid` with the perception and robot configs (may allocate; not per scan).
    pub fn new(grid: &OccupancyGrid, config: &PerceptionConfig, robot: &RobotConfig) -> Result<Pipeline, PipelineError> {
        let cloud = map_cloud(grid)?;
        let params = LocalizeParams::from(config);
        let mut localizer = Localizer::new(cloud, params.clone(), robot.laser.base_from_laser());
        // Scans under the gate's 50 points are decided by the global few-point rule on the
        // tracker's window (issue 13, `localize/few_points.rs`): the claims tracking must follow.
        match GlobalLocalizer::new(grid, params, robot.laser.base_from_laser(), GlobalParams::default()) {
            Ok(global) => localizer = localizer.with_few_point_proof(FewPointProof::new(global)),
            Err(e) => tracing::warn!("scans under 50 points are refused on this map: {e}"),
        }
        let settings = PlanSettings::new(&config.planner, robot.geometry.track_m)?;
        let replanner = Replanner::new(grid, settings)?;
        Ok(Pipeline {
            localizer,
            replanner,
            robot: robot.clone(),
            config: config.clone(),
            zone: None,
            path: Box::new(TimedPath::EMPTY),
            goal: None,
            localized_once: false,
            ranges_m: Vec::with_capacity(crate::lidar::MAX_BEAMS),
            motion: SweepMotion::new(),
        })
    }

    /// The plan in force (valid when `has_path`).
    pub fn path(&self) -> &TimedPath {
        &self.path
    }

    /// A plan exists.
    pub fn has_path(&self) -> bool {
        self.path.plan_id != 0
    }

    /// The goal, once set.
    pub fn goal(&self) -> Option<Pose2> {
        self.goal
    }

    /// The operator moved the robot or gave its pose: match from scratch around it.
    pub fn reset_localization(&mut self) {
        self.localized_once = false;
        self.localizer.forget_previous();
        self.motion.forget();
    }

    /// A match from the pose the operator gave, or from a global fix, has held (the per-scan
    /// tracker is localised).
    pub fn localized(&self) -> bool {
        self.localized_once
    }

    /// A global fix (issue 13) at `pose`: track from it, and plan from it at once when a goal is
    /// set (the old plan started where the robot was believed to be). Returns whether a new plan
    /// was made.
    pub fn relocalised(&mut self, pose: Pose2, stamp: Stamp) -> Result<bool, PlanError> {
        self.localized_once = true;
        self.localizer.forget_previous();
        self.motion.forget();
        let Some(goal) = self.goal else { return Ok(false) };
        self.replanner.plan_to(pose, goal, stamp, &mut self.path).map(|_| true)
    }

    /// A new goal: plan from `from` at once (thesis §7) once the robot is localised; before that
    /// the first matched scan plans (so its obstacles are already in the overlay). Returns
    /// whether a new plan was made; on failure the goal is kept and every scan tries again (the
    /// room may open).
    pub fn set_goal(&mut self, goal: Pose2, from: Pose2, stamp: Stamp) -> Result<bool, PlanError> {
        self.goal = Some(goal);
        if !self.localized_once {
            return Ok(false);
        }
        self.replanner.plan_to(from, goal, stamp, &mut self.path).map(|_| true)
    }

    /// The too-close verdict alone (no initial pose yet, so nothing to match from).
    pub fn check_only(&mut self, scan: &ScanInput<'_>) -> ScanResult {
        self.load_ranges(scan);
        ScanResult { too_close: self.zone.as_ref().map(|(_, _, zone)| zone.check(&self.ranges_m)), pose_in_map: scan.guess, ..ScanResult::default() }
    }

    fn load_ranges(&mut self, scan: &ScanInput<'_>) {
        self.ranges_m.clear();
        self.ranges_m.extend(scan.ranges_mm.iter().map(|&mm| f64::from(mm) * 1e-3));
        self.refresh_zone(&scan.geometry, scan.ranges_mm.len());
    }

    /// One scan.
    pub fn process(&mut self, scan: &ScanInput<'_>) -> ScanResult {
        let mut out = ScanResult { pose_in_map: scan.guess, ..ScanResult::default() };
        self.load_ranges(scan);
        out.too_close = self.zone.as_ref().map(|(_, _, zone)| zone.check(&self.ranges_m));

        let twist = if self.config.filters.deskew_turns { self.motion.twist_at(scan.scan_stamp, &scan.guess) } else { Pose2::default() };
        match self.localize(&scan.geometry, scan.guess, &twist, &mut out) {
            Ok(outcome) => {
                if outcome.localized {
                    let deskewed = twist.theta != 0.0 || twist.x != 0.0 || twist.y != 0.0;
                    let after = if deskewed { 0.0 } else { mid_sweep_s(&scan.geometry, scan.ranges_mm.len()) };
                    self.motion.matched(scan.scan_stamp, after, outcome.pose_in_map);
                } else {
                    self.motion.forget();
                }
                out.icp = outcome.icp;
                out.pose_in_map = outcome.pose_in_map;
                out.pose_fix = outcome.localized.then_some(outcome.pose_in_map);
                out.miss = outcome.miss;
                out.points_in_map = outcome.points_in_base.iter().map(|p| to_map(&outcome.pose_in_map, p)).collect();
                out.obstacles_in_map = if outcome.localized { outcome.obstacles_in_map } else { Vec::new() };
            }
            Err(e) => {
                self.motion.forget();
                out.error = Some(e.to_string());
            }
        }

        let started = Instant::now();
        self.replan(scan, &mut out);
        out.plan_ns = started.elapsed().as_nanos() as u64;
        out
    }

    /// The boundary scan depends only on the beam geometry: built once, rebuilt if it changes.
    fn refresh_zone(&mut self, geometry: &ScanGeometry, beams: usize) {
        if matches!(&self.zone, Some((g, n, _)) if g == geometry && *n == beams) {
            return;
        }
        let zone = TooCloseZone::new(
            &self.robot.geometry,
            &self.robot.laser.base_from_laser(),
            geometry,
            beams,
            &self.config.too_close,
            self.config.filters.self_hit_radius_m,
        );
        self.zone = Some((*geometry, beams, zone));
    }

    /// Filters once, then matches (timed apart into `out`); the same result as
    /// `Localizer::process` per candidate, since the filters do not depend on the guess.
    fn localize(&mut self, geometry: &ScanGeometry, guess: Pose2, twist: &Pose2, out: &mut ScanResult) -> Result<crate::localize::ScanOutcome, LocalizeError> {
        if !guess.is_finite() {
            return Err(LocalizeError::BadScan(format!("non-finite initial guess {guess:?}")));
        }
        let started = Instant::now();
        // De-skewed by the motion of the last matches while tracking (none before the first).
        let points = deskewed_points(&self.ranges_m, geometry, self.localizer.base_from_laser(), &self.localizer.params().filters, twist);
        out.filter_ns = started.elapsed().as_nanos() as u64;
        let started = Instant::now();
        let result = self.locate(points?, geometry, guess);
        out.icp_ns = started.elapsed().as_nanos() as u64;
        result
    }

    fn locate(&mut self, points: Vec<[f64; 2]>, geometry: &ScanGeometry, guess: Pose2) -> Result<crate::localize::ScanOutcome, LocalizeError> {
        // Only the search before the first match needs the points again: no copy per scan after it.
        let for_search = (!self.localized_once).then(|| points.clone());
        let first = self.localizer.locate_scan(points, Some((&self.ranges_m, geometry)), guess)?;
        if first.localized || self.localized_once {
            self.localized_once |= first.localized;
            return Ok(first);
        }
        let points = for_search.unwrap_or_default();
        // Not localised yet: a bounded search around the operator's pose, best RMS wins.
        let mut best: Option<crate::localize::ScanOutcome> = None;
        for &d in &SEARCH_OFFSETS_M {
            for k in 0..if d == 0.0 { 1 } else { 8 } {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                for &turn in &SEARCH_TURNS_RAD {
                    let candidate = Pose2::new(guess.x + d * a.cos(), guess.y + d * a.sin(), guess.theta + turn);
                    self.localizer.forget_previous();
                    let outcome = self.localizer.locate(points.clone(), candidate)?;
                    let better = match (&best, outcome.icp) {
                        (_, None) => false,
                        (None, Some(_)) => true,
                        (Some(b), Some(r)) => outcome.localized && (!b.localized || r.rms_m < b.icp.map_or(f64::INFINITY, |x| x.rms_m)),
                    };
                    if better {
                        best = Some(outcome);
                    }
                }
            }
        }
        let best = best.unwrap_or(first);
        self.localized_once = best.localized;
        if !best.localized {
            self.localizer.forget_previous();
        }
        Ok(best)
    }

    fn replan(&mut self, scan: &ScanInput<'_>, out: &mut ScanResult) {
        let Some(goal) = self.goal else { return };
        let obstacles: Vec<(f64, f64)> = out.obstacles_in_map.iter().map(|p| (p[0], p[1])).collect();
        if !self.has_path() {
            // No plan yet (just localised, or the goal was unreachable): put this scan's
            // obstacles into the overlay, then plan from where the robot is.
            if out.pose_fix.is_some() {
                let _ = self.replanner.on_scan(scan.scan_stamp.as_secs_f64(), &obstacles, out.pose_in_map, 0, scan.scan_stamp, &mut self.path);
                match self.replanner.plan_to(out.pose_in_map, goal, scan.scan_stamp, &mut self.path) {
                    Ok(_) => out.new_plan = true,
                    Err(e) => {
                        let pose = out.pose_in_map;
                        self.no_path(out, &e, pose, 0);
                    }
                }
            } else {
                out.no_path = true;
                out.no_path_reason = Some(NoPath { reason: NoPathReason::NotLocalized, at: None, detail: String::new() });
            }
            return;
        }
        if out.pose_fix.is_none() {
            // Obstacle points are only placed by a good match (thesis §6 step 7).
            return;
        }
        let decision = self.replanner.on_scan(scan.scan_stamp.as_secs_f64(), &obstacles, out.pose_in_map, scan.path_index, scan.scan_stamp, &mut self.path);
        match decision {
            Decision::Keep | Decision::KeepObstacleAtGoal => {}
            Decision::NewPlan { reason, .. } => {
                out.new_plan = true;
                out.obstacle_on_path = reason == crate::plan::ReplanReason::Obstacle;
            }
            Decision::NoPath(e) => {
                let pose = out.pose_in_map;
                self.no_path(out, &e, pose, scan.path_index);
                out.obstacle_on_path = true;
            }
        }
    }

    /// Records "no path" and why: the planner's error says which end is unusable; a split free
    /// space with unknown obstacles in the overlay is blamed on them (the static map was
    /// planned on when the goal was set), and the one nearest the path ahead is named.
    fn no_path(&self, out: &mut ScanResult, e: &PlanError, pose: Pose2, path_index: usize) {
        out.no_path = true;
        let reason = match e {
            PlanError::StartOffMap { .. } => NoPathReason::StartOffMap,
            PlanError::StartBlocked { .. } => NoPathReason::StartInObstacle,
            PlanError::GoalOffMap { .. } => NoPathReason::GoalOffMap,
            PlanError::GoalInObstacle { .. } | PlanError::GoalBlocked { .. } => NoPathReason::GoalInObstacle,
            PlanError::NoPath if !self.replanner.overlay().is_empty() => NoPathReason::BlockedByObstacles,
            PlanError::NoPath => NoPathReason::MapSplit,
            _ => NoPathReason::Other,
        };
        let at = (reason == NoPathReason::BlockedByObstacles).then(|| self.blocking_obstacle(pose, path_index)).flatten();
        out.no_path_reason = Some(NoPath { reason, at, detail: e.to_string() });
    }

    /// The overlay cell nearest the path ahead (or, without a path, nearest the robot).
    fn blocking_obstacle(&self, pose: Pose2, path_index: usize) -> Option<[f64; 2]> {
        let frame = self.replanner.planner().frame();
        let ahead = self.path.valid_points().get(path_index..).unwrap_or(&[]);
        // Every 5th path point (≥ 1 cm apart) is close enough to rank obstacles by.
        let targets: Vec<(f64, f64)> = if ahead.is_empty() { vec![(pose.x, pose.y)] } else { ahead.iter().step_by(5).map(|p| (p.x, p.y)).collect() };
        let distance = |(x, y): (f64, f64)| targets.iter().map(|t| (t.0 - x).hypot(t.1 - y)).fold(f64::INFINITY, f64::min);
        self.replanner
            .overlay()
            .cells()
            .map(|i| frame.to_map(frame.centre(i)))
            .min_by(|a, b| distance(*a).total_cmp(&distance(*b)))
            .map(|(x, y)| [x, y])
    }
}

fn to_map(pose: &Pose2, p: &[f64; 2]) -> [f64; 2] {
    let (x, y) = pose.transform_point(p[0], p[1]);
    [x, y]
}

/// Why a pipeline could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The map cloud or a localisation parameter.
    #[error("localisation: {0}")]
    Localize(#[from] LocalizeError),
    /// A planner setting or the map.
    #[error("planner: {0}")]
    Plan(#[from] PlanError),
}
