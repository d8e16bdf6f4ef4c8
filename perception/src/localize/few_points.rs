//! Few-point scans in tracking (issue 13, soak seed 1 run 10): a scan with fewer filtered points
//! than the gate's `min_inliers` (50) is refused by tracking whatever it shows, yet the whole-map
//! search claims such a scan (20–49 points) under a proof (`global/params.rs` `few_points`):
//! the list of distinct places scoring within 0.8 of the best is complete, every one of them
//! stands the widened beam margin 3σ·√(50/n) behind the claim, the claim's refinement passes the
//! gate (with the scan's points as its inlier floor) and its beams agree ≥ 0.99. A claim that
//! tracking then refused left rt-loop without pose fixes (run 10: 44–45 points at the start,
//! `pose_fix_lost`).
//!
//! Near a known pose the same proof is run on the window the tracker trusts its guess to
//! (`LocalizeParams::window`, the pre-alignment's ±0.35 m / ±16°, the benchmark's 0.3 m / 15°
//! perturbation with margin): the search covers every pose of the window instead of the map, so
//! it is the global rule's proof over the places the robot can be, and much cheaper (a few
//! distinct places instead of up to 320). The same code decides ([`GlobalLocalizer::localize_in`]),
//! so a scan is never accepted by tracking on weaker evidence than the claim it follows.

use shared_types::Pose2;

use super::prealign::SearchWindow;
use super::refine::MatchOutcome;
use super::{extract_obstacles, Cloud, LocalizeParams, ScanGeometry};
use crate::correlative::SearchWindow as Window;
use crate::global::GlobalLocalizer;

/// The whole-map localiser whose few-point rule tracking borrows, on the tracker's window.
#[derive(Debug)]
pub struct FewPointProof {
    global: GlobalLocalizer,
}

impl FewPointProof {
    /// The proof on `global`'s map (build it on the same map and parameters as the tracker).
    pub fn new(global: GlobalLocalizer) -> FewPointProof {
        FewPointProof { global }
    }

    /// Whether `points` filtered points are a few-point scan the proof may decide: fewer than
    /// the gate needs (`gate_min_inliers`) and within the global rule's 20–49.
    pub fn applies(&self, points: usize, gate_min_inliers: usize) -> bool {
        let g = self.global.params();
        points < gate_min_inliers && (g.min_points..g.few_points).contains(&points)
    }

    /// The proof on the scan `ranges` (m, raw) within `window` of `guess`: the gated refinement
    /// the few-point rule claims, or why it refused (the rule's own words).
    pub fn prove(&mut self, ranges: &[f64], geometry: &ScanGeometry, guess: Pose2, window: SearchWindow) -> Result<MatchOutcome, String> {
        let window = Window::around(guess, window.half_xy_m, window.half_theta_rad);
        match self.global.localize_in(ranges, geometry, &window) {
            Ok(outcome) => outcome.result.map(|fix| fix.outcome).map_err(|why| why.to_string()),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Decides the few-point scan `points` (in `base`, filtered from `scan`) near `guess` on the
    /// tracker's window: the proved refinement, the points farther than the extraction
    /// distance from `map` at it (in `map`) and the share of the scan it explains; `None` when
    /// the scan is not a few-point scan or the proof refused it.
    pub(super) fn decide(&mut self, points: &[[f64; 2]], scan: (&[f64], &ScanGeometry), guess: Pose2, map: &Cloud, params: &LocalizeParams) -> Option<(MatchOutcome, Vec<[f64; 2]>, f64)> {
        if !self.applies(points.len(), params.gate.min_inliers) {
            return None;
        }
        match self.prove(scan.0, scan.1, guess, params.window) {
            Ok(refined) => {
                let obstacles = extract_obstacles(points, &refined.pose, map, params.obstacles.extraction_distance_m);
                let explained = 1.0 - obstacles.len() as f64 / points.len().max(1) as f64;
                tracing::trace!(points = points.len(), x = refined.pose.x, y = refined.pose.y, theta = refined.pose.theta, explained, "few-point scan proved near the guess");
                Some((refined, obstacles, explained))
            }
            Err(why) => {
                tracing::trace!(points = points.len(), %why, "few-point scan not proved near the guess");
                None
            }
        }
    }
}
