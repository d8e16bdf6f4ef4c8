//! The multi-resolution branch-and-bound correlative scan matcher: Hess, Kohler, Rapp, Andor,
//! "Real-Time Loop Closure in 2D LIDAR SLAM" (ICRA 2016), §V.C, as Cartographer's
//! `fast_correlative_scan_matcher_2d.cc` does it. Shared by global localisation
//! ([`crate::global`]) and map building (loop-closure search).
//!
//! - [`MatchGrid`]: what a scan is scored against — a likelihood per cell (`u8`, 255 on a wall,
//!   falling off as a Gaussian of the distance to it) and where the robot may stand.
//! - [`Pyramid`]: the precomputed max-grids of §V.C: level `k` holds, per cell, the maximum of
//!   the `2^k × 2^k` block above and to the right of it, so one lookup per point bounds the score of
//!   every pose in a block of translations (Eq. 14–15).
//! - [`CorrelativeMatcher`]: depth-first branch and bound over x, y and heading in a
//!   [`SearchWindow`] (a centre with linear and angular extents, or the whole map), exact at the
//!   finest level: it returns the pose of the lattice with the highest score, as a brute force over
//!   the lattice would (a test holds it to that). [`CorrelativeMatcher::best_excluding`] finds the best
//!   pose outside a neighbourhood, which is how a caller asks "is there a different place that
//!   fits nearly as well?".
//!
//! - [`DistanceField`]: the continuous refinement after the search (sub-cell pose).
//!
//! Plain data in, plain data out: no threads, clocks or I/O.

mod grid;
mod pyramid;
mod refine;
mod search;

pub use grid::{GridParams, MatchGrid};
pub use pyramid::{CellBox, Pyramid};
pub use refine::{DistanceField, SubCell};
pub use search::{CorrelativeMatcher, Distinct, Exclusion, Match, SearchStats, SearchWindow};

/// Why a matcher cannot be built or asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrelativeError {
    /// The map has no occupied cell: nothing for a scan to match.
    #[error("the map has no walls (no occupied cell), so a scan cannot be placed on it")]
    NoWalls,
    /// The map has no free cell the robot could stand on.
    #[error("the map has no free cell for the robot to stand on")]
    NoFreeSpace,
    /// A parameter is out of range.
    #[error("{name}: {reason}")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The grid's cell vectors do not match its size.
    #[error("grid of {width} × {height} cells has {values} values and {free} free flags")]
    BadGrid {
        /// Cells per row.
        width: usize,
        /// Rows.
        height: usize,
        /// Length of the value vector.
        values: usize,
        /// Length of the free-flag vector.
        free: usize,
    },
    /// A point or pose is NaN or infinite.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}
