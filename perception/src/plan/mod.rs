//! Path planning and replanning on the occupancy grid (thesis §7), as plain functions and structs
//! over plain data: no processes, clocks or I/O; time comes in as numbers.
//!
//! Stages of a plan, each a method of [`Planner`] so a benchmark can time them:
//! 1. inflation — exact Euclidean distance transform (`edt`), cells closer than the safety
//!    distance are blocked; after an overlay change only a window is redone (`inflate`);
//! 2. the distance field from the goal (`field`), exact octile, reused for every start;
//! 3. steepest descent from the start to the goal;
//! 4. smoothing and even resampling that never enter the band (`smooth`);
//! 5. the time law (`timing`);
//! 6. the `robot/path` payload, filled in place.
//!
//! [`Replanner`] adds the per-scan part: the obstacle overlay with persistence (`overlay`), the
//! on-path test and the keep / new plan / no path decision (`replan`).

mod edt;
mod field;
mod finish;
mod inflate;
mod overlay;
mod planner;
mod replan;
mod settings;
mod smooth;
mod timing;

pub use edt::{squared_edt, EdtScratch, FAR};
pub use overlay::ObstacleOverlay;
pub use planner::{GridFrame, PlanInfo, Planner};
pub use overlay::OverlayChange;
pub use replan::{check_path, Decision, PathBlock, ReplanReason, Replanner};
pub use settings::PlanSettings;
pub use timing::{peaks, time_law, Limits, Peaks, TimingScratch};

/// Why no plan was made. Every variant names the input at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A setting the planner cannot work with.
    #[error("key `{key}`: {reason}")]
    Setting {
        /// The dotted config key.
        key: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The map cannot be planned on.
    #[error("map: {0}")]
    BadMap(String),
    /// A pose or id that is not usable.
    #[error("{0}")]
    BadInput(String),
    /// The start lies outside the map.
    #[error("start ({x:.3}, {y:.3}) m lies outside the map")]
    StartOffMap {
        /// x in `map` (m).
        x: f64,
        /// y in `map` (m).
        y: f64,
    },
    /// The start and everything near it is inside the inflated band.
    #[error("start ({x:.3}, {y:.3}) m lies in the inflated band with no free cell within {search_m:.3} m")]
    StartBlocked {
        /// x in `map` (m).
        x: f64,
        /// y in `map` (m).
        y: f64,
        /// How far the start alignment searched (m).
        search_m: f64,
    },
    /// The goal lies outside the map.
    #[error("goal ({x:.3}, {y:.3}) m lies outside the map")]
    GoalOffMap {
        /// x in `map` (m).
        x: f64,
        /// y in `map` (m).
        y: f64,
    },
    /// The goal cell is an obstacle (map, unknown counted as obstacle, or overlay).
    #[error("goal ({x:.3}, {y:.3}) m lies inside an obstacle")]
    GoalInObstacle {
        /// x in `map` (m).
        x: f64,
        /// y in `map` (m).
        y: f64,
    },
    /// The goal lies in the inflated band and no free cell is within the tolerance.
    #[error("goal ({x:.3}, {y:.3}) m lies in the inflated band with no free cell within the goal tolerance {tolerance_m:.3} m")]
    GoalBlocked {
        /// x in `map` (m).
        x: f64,
        /// y in `map` (m).
        y: f64,
        /// `planner.goal_tolerance_m`.
        tolerance_m: f64,
    },
    /// The goal cannot be reached from the start (the free space is split).
    #[error("no path: the goal cannot be reached from the start (the free space is split)")]
    NoPath,
    /// The smoothed path has more corners than the payload has points.
    #[error("the path has {corners} corners, more than the {} points a path can hold", shared_types::channels::PATH_CAPACITY)]
    PathTooComplex {
        /// Corners of the polyline.
        corners: usize,
    },
    /// A broken invariant (a bug): the payload was not written.
    #[error("internal planner error: {0}")]
    Internal(String),
}
