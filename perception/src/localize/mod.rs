//! Localisation, thesis §6: scan → points → median and reduction filters → unknown-obstacle
//! filter → ICP against the map → obstacle points in `map`; the too-close check; scan-to-scan
//! matching on the same ICP. Plain data in, plain data out: no processes, serial or clocks.
//!
//! Frames (REP 103): scan points are expressed in `base` (the laser mount applied once in
//! [`points::scan_to_points`]), so ICP estimates `map_from_base` directly.
//!
//! Per scan, the perception process calls [`TooCloseZone::check`] on the raw ranges (§6 step 2)
//! and [`Localizer::process`] (steps 1, 3–7), which returns the filtered points, the match and
//! the obstacle points in `map`. [`ScanOdometer`] chains scan-to-scan matches instead.
//!
//! ICP defaults to the point-to-line metric ([`Metric`]); the thesis's point-to-point SVD is
//! kept and selectable, but it settles too slowly for the 30-iteration, 0.1 mm limits.

pub mod align;
pub mod align_line;
pub mod cloud;
pub mod degeneracy;
pub mod few_points;
pub mod icp;
pub mod localizer;
pub mod map_cloud;
pub mod median;
pub mod miss;
pub mod min_pyramid;
pub mod obstacles;
pub mod occlusion;
pub mod points;
pub mod prealign;
pub mod reduction;
pub mod refine;
pub mod scan_to_scan;
pub mod segment_grid;
pub mod too_close;
pub mod wall_match;

pub use cloud::{Closest, Cloud};
pub use few_points::FewPointProof;
pub use icp::{icp, IcpResult, Metric};
pub use localizer::{filtered_points, LocalizeParams, Localizer, Miss, ScanOutcome};
pub use map_cloud::{map_cloud, map_edge_points};
pub use median::median_filter;
pub use obstacles::{extract_obstacles, unknown_object_filter};
pub use points::{scan_to_points, ScanGeometry};
pub use prealign::{Aligned, DistanceGrid, SearchWindow};
pub use reduction::reduction_filter;
pub use refine::{refine, Gate, MatchOutcome, Rejection};
pub use scan_to_scan::{ScanOdometer, ScanToScanStep};
pub use too_close::{TooCloseVerdict, TooCloseZone};

/// Ranges below this are the URG's error codes, not distances (thesis §6 step 1; scip2.md).
pub const DMIN_M: f64 = 0.020;

/// Input localisation cannot work with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalizeError {
    /// A cloud to match against has no points.
    #[error("the {what} cloud has no points")]
    EmptyCloud {
        /// Which cloud ("map", "previous scan").
        what: &'static str,
    },
    /// A cloud point is NaN or infinite.
    #[error("the {what} cloud has a non-finite point at index {index}")]
    NonFinitePoint {
        /// Which cloud.
        what: &'static str,
        /// Index of the point.
        index: usize,
    },
    /// kiddo refused the points.
    #[error("cannot build the k-d tree of the {what} cloud: {reason}")]
    KdTree {
        /// Which cloud.
        what: &'static str,
        /// kiddo's message.
        reason: String,
    },
    /// A parameter is out of its range.
    #[error("{name}: {reason}")]
    BadParameter {
        /// Dotted config key.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A scan's geometry is unusable.
    #[error("scan: {0}")]
    BadScan(String),
}
