//! The match on the wall points alone (issue 13, the soak's stalls with boxes in view): when the
//! gate refuses a scan, the points that lie short of the map's walls along their beams, in the
//! map's free space, are set aside as occluders ([`super::occlusion::split_occluders`]) and the
//! rest is refined and gated again. Seed 1 run 12 stood 15.8 s on "the map explains only 57 %" /
//! "only 53 % of the points matched" with the true error ~1 cm: the ratios counted the boxes'
//! points against the pose. Run 20 stood 45 s on "ambiguous": the ambiguity restarts, run on all
//! points, settled with box points on walls, and the boxes' truncated residuals, equal at both
//! solutions, compressed the cost ratio towards 1.
//!
//! What stays as strict as before: the gate runs in full on the wall points (residuals, inlier
//! ratio, degeneracy, covariance, guess, the ambiguity restarts on the same points); a point
//! beyond a mapped wall is never excused and counts against the inlier ratio and the share
//! explained; and too few wall points left (absolute or as a share of the scan) is a refusal, so
//! a scan that sees only boxes is not matched on the few wall points between them.

use super::occlusion::{split_occluders, Split};
use super::refine::{refine, MatchOutcome};
use super::{Cloud, LocalizeParams};
use shared_types::Pose2;

/// Below this share of the scan's points on or beyond walls the wall points are too few to
/// stand for the scan: more than three fifths of it on unknown objects (run 12's refused scans
/// had 53–59 % of their points near walls).
pub const MIN_WALL_SHARE: f64 = 0.4;

/// Why the wall points were not matched, or the match on them.
#[derive(Debug, Clone, PartialEq)]
pub enum WallMiss {
    /// Fewer wall points than the gate's `min_inliers` or than [`MIN_WALL_SHARE`] of the scan.
    TooFewMapPoints {
        /// Wall points left.
        wall: usize,
        /// Points of the scan.
        points: usize,
    },
    /// Too many beams passed through walls (the fraction) to excuse anything.
    ThroughWalls(f64),
    /// The gate refused the match on the wall points, or the map explains too little of them
    /// at it (`explained`).
    Refused {
        /// The refined match on the wall points (boxed: the error stays small).
        refined: Box<MatchOutcome>,
        /// The share of the wall points the map explains at it.
        explained: f64,
    },
}

/// A match on the wall points the gate accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct WallMatch {
    /// The refinement on the wall points at the start pose.
    pub refined: MatchOutcome,
    /// The scan split at the refined pose.
    pub split: Split,
}

/// Refines `start` on the wall points of `points_in_base` (those not excused as occluders at
/// `start`) and gates the result; at the refined pose the split is made again and must still
/// leave enough wall points, fewer than `max_through` of the scan beyond walls, and at least
/// `[icp] min_inlier_ratio` of the wall points explained.
pub fn match_on_walls(
    map: &Cloud,
    params: &LocalizeParams,
    base_from_laser: &Pose2,
    points_in_base: &[[f64; 2]],
    start: Pose2,
    max_through: f64,
) -> Result<WallMatch, WallMiss> {
    let distance = params.obstacles.extraction_distance_m;
    let check = |split: &Split| -> Result<(), WallMiss> {
        let n = points_in_base.len();
        if split.wall.len() < params.gate.min_inliers || (split.wall.len() as f64) < MIN_WALL_SHARE * n as f64 {
            return Err(WallMiss::TooFewMapPoints { wall: split.wall.len(), points: n });
        }
        let through = split.through as f64 / n.max(1) as f64;
        if through >= max_through {
            return Err(WallMiss::ThroughWalls(through));
        }
        Ok(())
    };
    let first = split_occluders(map, points_in_base, start, base_from_laser, distance);
    check(&first)?;
    let refined = refine(map, &first.wall, start, &params.icp, params.metric, &params.gate);
    let split = split_occluders(map, points_in_base, refined.pose, base_from_laser, distance);
    if refined.accepted() {
        check(&split)?;
    }
    let explained = split.explained();
    if !refined.accepted() || explained < params.icp.min_inlier_ratio {
        return Err(WallMiss::Refused { refined: Box::new(refined), explained });
    }
    Ok(WallMatch { refined, split })
}
