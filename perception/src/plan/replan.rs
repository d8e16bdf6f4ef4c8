//! Replanning per scan (thesis §7 and the Z4 state of §9): obstacle points go into the overlay;
//! one lying on the path ahead of the robot (closer than safety distance − margin) triggers a
//! plan from the current pose on map + overlay, with a new plan id. An obstacle at the goal
//! (within √2 · safety distance, thesis §7) keeps the path: the stop logic handles it. When no
//! path exists the old one is kept and the next scan tries again; when obstacles the current
//! plan went around expire, the planner plans again, so the original path returns.

use shared_types::channels::{PathPoint, TimedPath};
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

use super::overlay::{ObstacleOverlay, OverlayChange};
use super::planner::{PlanInfo, Planner};
use super::settings::PlanSettings;
use super::PlanError;

/// Where obstacles lie relative to the path ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathBlock {
    /// Nothing on the path ahead.
    Clear,
    /// Something is on the path, but only at the goal.
    AtGoal,
    /// An obstacle lies on the path; `path_index` is the first point it blocks.
    Ahead {
        /// Index of the first blocked path point.
        path_index: usize,
    },
}

/// Why a new plan was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplanReason {
    /// An obstacle lies on the path ahead.
    Obstacle,
    /// Obstacles the current plan avoided have gone.
    Cleared,
}

/// The outcome of one scan.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// No goal yet, or nothing on the path ahead: keep the path.
    Keep,
    /// An obstacle is on the path only at the goal: keep the path (the stop logic handles it).
    KeepObstacleAtGoal,
    /// A new plan was written into the path.
    NewPlan {
        /// Its id.
        plan_id: u64,
        /// Why it was made.
        reason: ReplanReason,
        /// What the planner did.
        info: PlanInfo,
    },
    /// A replan was needed but failed (e.g. no path: the room is split); the old path is kept
    /// and the next scan tries again.
    NoPath(PlanError),
}

/// Tests obstacle points against `path[from..]`: any point closer than `radius` to a path point
/// is on the path, unless it lies within `goal_radius` of `goal` (then it only counts as at the
/// goal). Points and path in `map`, metres.
pub fn check_path(
    path: &[PathPoint],
    from: usize,
    obstacles: impl Iterator<Item = (f64, f64)>,
    radius: f64,
    goal: (f64, f64),
    goal_radius: f64,
) -> PathBlock {
    let ahead = path.get(from..).unwrap_or(&[]);
    if ahead.is_empty() {
        return PathBlock::Clear;
    }
    let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
    for p in ahead {
        lo = (lo.0.min(p.x), lo.1.min(p.y));
        hi = (hi.0.max(p.x), hi.1.max(p.y));
    }
    let r2 = radius * radius;
    let mut first: Option<usize> = None;
    let mut at_goal = false;
    for (ox, oy) in obstacles {
        if ox < lo.0 - radius || ox > hi.0 + radius || oy < lo.1 - radius || oy > hi.1 + radius {
            continue;
        }
        let Some(k) = ahead.iter().position(|p| (p.x - ox).powi(2) + (p.y - oy).powi(2) < r2) else { continue };
        if (ox - goal.0).hypot(oy - goal.1) < goal_radius {
            at_goal = true;
        } else if first.is_none_or(|f| k < f) {
            first = Some(k);
        }
    }
    match (first, at_goal) {
        (Some(k), _) => PathBlock::Ahead { path_index: from + k },
        (None, true) => PathBlock::AtGoal,
        (None, false) => PathBlock::Clear,
    }
}

/// The planner with its overlay and the state between scans.
#[derive(Debug)]
pub struct Replanner {
    planner: Planner,
    overlay: ObstacleOverlay,
    goal: Option<Pose2>,
    next_plan_id: u64,
    /// Overlay cells the current plan was made around (sorted).
    avoided: Vec<usize>,
    planning_cells: Vec<usize>,
    obstacle_centres: Vec<(f64, f64)>,
}

impl Replanner {
    /// A replanner on the static `grid`.
    pub fn new(grid: &OccupancyGrid, settings: PlanSettings) -> Result<Replanner, PlanError> {
        let persistence = settings.config.obstacle_persistence_s;
        Ok(Replanner {
            planner: Planner::new(grid, settings)?,
            overlay: ObstacleOverlay::new(persistence),
            goal: None,
            next_plan_id: 1,
            avoided: Vec::new(),
            planning_cells: Vec::new(),
            obstacle_centres: Vec::new(),
        })
    }

    /// The planner (for its grid frame and inflated cells).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The overlay.
    pub fn overlay(&self) -> &ObstacleOverlay {
        &self.overlay
    }

    /// Plans from `start` to a new `goal` on map + current overlay and writes `path` (with a new
    /// id). On error the path is untouched and the goal is not adopted.
    pub fn plan_to(&mut self, start: Pose2, goal: Pose2, stamp: Stamp, path: &mut TimedPath) -> Result<PlanInfo, PlanError> {
        let info = self.plan_with_overlay(start, goal, stamp, path)?;
        self.goal = Some(goal);
        Ok(info)
    }

    /// One scan: `obstacle_points` are this scan's unknown-object points in `map` (thesis §6
    /// step 7), `scan_time_s` its time on the caller's clock, `pose` the robot's pose and
    /// `path_index` its index on `path` (the plan in force, replaced on `NewPlan`).
    pub fn on_scan(
        &mut self,
        scan_time_s: f64,
        obstacle_points: &[(f64, f64)],
        pose: Pose2,
        path_index: usize,
        stamp: Stamp,
        path: &mut TimedPath,
    ) -> Decision {
        let frame = self.planner.frame();
        let _: OverlayChange = self.overlay.update(&frame, scan_time_s, obstacle_points);
        let Some(goal) = self.goal else { return Decision::Keep };
        let c = &self.planner.settings().config;
        let (radius, goal_radius) = (c.safety_distance_m - c.replan_margin_m, c.safety_distance_m * std::f64::consts::SQRT_2);
        self.obstacle_centres.clear();
        self.obstacle_centres.extend(self.overlay.cells().map(|i| frame.to_map(frame.centre(i))));
        let block = check_path(path.valid_points(), path_index, self.obstacle_centres.iter().copied(), radius, (goal.x, goal.y), goal_radius);
        // Only when everything the plan went around has expired: obstacle points flicker from
        // scan to scan (noise, viewpoint), and "any cell gone" replanned on nearly every scan.
        let cleared = !self.avoided.is_empty() && self.avoided.iter().all(|&i| !self.overlay.contains(i));
        let reason = match block {
            PathBlock::Ahead { .. } => ReplanReason::Obstacle,
            _ if cleared => ReplanReason::Cleared,
            PathBlock::AtGoal => return Decision::KeepObstacleAtGoal,
            PathBlock::Clear => return Decision::Keep,
        };
        match self.plan_with_overlay(pose, goal, stamp, path) {
            Ok(info) => Decision::NewPlan { plan_id: path.plan_id, reason, info },
            Err(e) => Decision::NoPath(e),
        }
    }

    /// Plans on map + overlay, leaving out overlay cells at the goal (they are the stop logic's).
    fn plan_with_overlay(&mut self, start: Pose2, goal: Pose2, stamp: Stamp, path: &mut TimedPath) -> Result<PlanInfo, PlanError> {
        let frame = self.planner.frame();
        let goal_radius = self.planner.settings().config.safety_distance_m * std::f64::consts::SQRT_2;
        self.planning_cells.clear();
        for i in self.overlay.cells() {
            let (x, y) = frame.to_map(frame.centre(i));
            if (x - goal.x).hypot(y - goal.y) >= goal_radius {
                self.planning_cells.push(i);
            }
        }
        self.planning_cells.sort_unstable();
        self.planner.set_overlay(&self.planning_cells);
        let info = self.planner.plan(start, goal, self.next_plan_id, stamp, path)?;
        self.next_plan_id += 1;
        std::mem::swap(&mut self.avoided, &mut self.planning_cells);
        Ok(info)
    }
}
