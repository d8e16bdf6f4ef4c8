//! De-skewing tracking scans (issues 13/17): the URG-04LX measures its 240° in about 67 ms of
//! each 100 ms turn (scip2.md §4: 97.66 µs per step of 2π/1024), so while the robot turns each
//! beam sees the room from a different heading. Matched as one rigid scan, the sweep fits the
//! pose at about mid-sweep, not the stamp's (its first beam), and leaves a bent residual: on soak
//! seed 1 run 12 (main) the accepted matches while turning in place lay a median 0.0081 rad from
//! the truth at the stamp but 0.0025 rad from the truth at mid-sweep.
//!
//! Each point is moved to where `base` was at the stamp under constant velocity over the sweep
//! ([`crate::slam::deskew`], as for map building). The velocity is that of the last two accepted
//! matches (the plant's measured motion, one scan interval old; Cartographer's pose extrapolator
//! does the same, Hess et al. 2016 §III), not rt-loop's model: the model integrates the commanded
//! motion, which the plant fulfils only to 62–93 % (thesis §3), and is pulled by the dual loop's
//! correction (thesis §8). It is also what `perception replay` can rebuild exactly: the pipeline
//! keeps it from its own matches.

use std::f64::consts::TAU;

use shared_types::config::perception::Filters;
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

use crate::localize::points::is_valid_range;
use crate::localize::{median_filter, reduction_filter, scan_to_points, LocalizeError, ScanGeometry};
use crate::slam::deskew::{deskew, twist};
use crate::slam::ScanInput as SweepScan;

/// Seconds the URG-04LX needs per radian of sweep: 600 rpm, one turn in 0.1 s (scip2.md §4).
pub const SWEEP_S_PER_RAD: f64 = 0.1 / TAU;
/// Matches further apart than this (s) give no velocity: at most one scan between them went
/// unprocessed (a busy machine drops scans). A scan that missed the gate in between also ends
/// the pair ([`SweepMotion::forget`]): around a miss the matches are doubtful (soak seed 1 run 8
/// at 141.6 s: a pair around a miss, each ~2 cm off, gave 0.18 rad/s for a 0.04 rad/s turn).
const MAX_PAIR_S: f64 = 0.25;
/// A velocity beyond these (m/s, rad/s) is not the robot's (the fast configs drive at most
/// 0.225 m/s and 1.2 rad/s): a doubtful pair of matches, the sweep is used as measured.
const MAX_SPEED_MPS: f64 = 1.0;
const MAX_TURN_RADPS: f64 = 2.5;
/// Below this turn rate (rad/s) the pair's heading difference is mostly the matches' own noise
/// (~1 mrad each, 0.1 s apart) and the sweep's skew (< 2 mrad) less than that.
const MIN_TURN_RADPS: f64 = 0.03;

/// The velocity of `base` from the last two accepted matches.
#[derive(Debug, Clone, Default)]
pub struct SweepMotion {
    last: Option<(Stamp, Pose2)>,
    twist: Pose2,
}

impl SweepMotion {
    /// No velocity known.
    pub fn new() -> SweepMotion {
        SweepMotion::default()
    }

    /// An accepted match of a scan stamped `stamp`, whose pose belongs `after_s` seconds later:
    /// 0 for a de-skewed scan (moved to its stamp), [`mid_sweep_s`] for one matched as measured
    /// (a rigid fit of a turning sweep is the pose at about mid-sweep). Mixing the two kinds in
    /// one pair would make the velocity swing scan by scan (67 or 133 ms of turn in 100 ms). Sets
    /// the velocity since the previous match (zero when that one is too old, or the velocity
    /// implausible).
    pub fn matched(&mut self, stamp: Stamp, after_s: f64, pose: Pose2) {
        let stamp = stamp.add_secs_f64(after_s);
        self.twist = match self.last {
            Some((then, before)) if stamp > then && stamp.secs_since(then) <= MAX_PAIR_S => {
                let v = twist(&before, 0.0, &pose, stamp.secs_since(then));
                let plausible = v.x.hypot(v.y) <= MAX_SPEED_MPS && v.theta.abs() <= MAX_TURN_RADPS;
                if plausible {
                    // The turn only: see the module's note on translation.
                    Pose2::new(0.0, 0.0, v.theta)
                } else {
                    Pose2::default()
                }
            }
            _ => Pose2::default(),
        };
        self.last = Some((stamp, pose));
    }

    /// Forgets the matches (a scan missed the gate, or the pose was reset: an initial pose, a
    /// loss, a global fix).
    pub fn forget(&mut self) {
        *self = SweepMotion::default();
    }

    /// The velocity to de-skew a scan at `stamp` with, whose ICP guess is `guess` (the last
    /// match moved by rt-loop's model): the matches' turn rate, but no faster than the turn from
    /// the last match to the guess and zero when the two turn opposite ways (a doubtful pair
    /// is not used to bend a scan the model says is not turning so). Zero when the last match is
    /// too old or the rate below [`MIN_TURN_RADPS`].
    pub fn twist_at(&self, stamp: Stamp, guess: &Pose2) -> Pose2 {
        let Some((then, last)) = self.last else { return Pose2::default() };
        if !(stamp > then && stamp.secs_since(then) <= MAX_PAIR_S) {
            return Pose2::default();
        }
        let model = wrap_angle(guess.theta - last.theta) / stamp.secs_since(then);
        let measured = self.twist.theta;
        let rate = if model * measured > 0.0 { measured.signum() * measured.abs().min(model.abs()) } else { 0.0 };
        if rate.abs() < MIN_TURN_RADPS {
            return Pose2::default();
        }
        Pose2::new(0.0, 0.0, rate)
    }
}

/// When, after the stamp, the middle beam of `beams` was measured (s).
pub fn mid_sweep_s(geometry: &ScanGeometry, beams: usize) -> f64 {
    0.5 * beams.saturating_sub(1) as f64 * geometry.angle_increment.abs() * SWEEP_S_PER_RAD
}

/// [`crate::localize::filtered_points`] with each point moved to `base` at the scan's stamp under
/// `twist` (`base` velocity, m/s, m/s, rad/s): median, points, de-skew, reduction. Beam `i` of
/// `ranges` was measured `i · |angle_increment| · SWEEP_S_PER_RAD` after the stamp. Without
/// motion the same points as `filtered_points`.
pub fn deskewed_points(ranges: &[f64], geometry: &ScanGeometry, base_from_laser: &Pose2, filters: &Filters, twist: &Pose2) -> Result<Vec<[f64; 2]>, LocalizeError> {
    if twist.x == 0.0 && twist.y == 0.0 && twist.theta == 0.0 {
        return crate::localize::filtered_points(ranges, geometry, base_from_laser, filters);
    }
    geometry.check()?;
    let keep = |r: f64| is_valid_range(r, geometry, filters);
    let smoothed = median_filter(ranges, filters.median_window, keep);
    let points = scan_to_points(&smoothed, geometry, base_from_laser, filters);
    // The same beams scan_to_points keeps, in the same order: their times.
    let per_beam = geometry.angle_increment.abs() * SWEEP_S_PER_RAD;
    let beam_times: Vec<f64> =
        smoothed.iter().enumerate().filter(|(_, &r)| keep(r) && r >= filters.self_hit_radius_m).map(|(i, _)| i as f64 * per_beam).collect();
    let sweep = SweepScan { stamp: 0.0, odom: Pose2::default(), points, beam_times, base_from_laser: *base_from_laser };
    let mut moved = Vec::with_capacity(sweep.points.len());
    deskew(&sweep, twist, &mut moved);
    Ok(reduction_filter(&moved, filters.reduction_radius_m))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn s(ms: u64) -> Stamp {
        Stamp::from_nanos(ms * 1_000_000)
    }

    #[test]
    fn velocity_from_consecutive_matches_only() {
        let mut m = SweepMotion::new();
        // The model turns faster than the plant (thesis §3): its guess is 0.09 rad on.
        let guess = |last: f64| Pose2::new(1.0, 1.0, last + 0.09);
        m.matched(s(1000), 0.0, Pose2::new(1.0, 1.0, 0.0));
        assert_eq!(m.twist_at(s(1100), &guess(0.0)), Pose2::default());
        m.matched(s(1100), 0.0, Pose2::new(1.0, 1.0, 0.05));
        assert!((m.twist_at(s(1200), &guess(0.05)).theta - 0.5).abs() < 1e-9);
        // No faster than the model's turn, and not against it.
        assert!((m.twist_at(s(1200), &Pose2::new(1.0, 1.0, 0.08)).theta - 0.3).abs() < 1e-9);
        assert_eq!(m.twist_at(s(1200), &Pose2::new(1.0, 1.0, 0.0)), Pose2::default());
        // A match of a sweep as measured belongs to mid-sweep: 0.05 rad in 0.1 − 0.033 s.
        m.matched(s(1200), 0.033, Pose2::new(1.0, 1.0, 0.1));
        assert!((m.twist_at(s(1300), &guess(0.1)).theta - 0.05 / 0.133).abs() < 1e-9);
        // Too long since the last match: the sweep is used as measured.
        assert_eq!(m.twist_at(s(1500), &guess(0.1)), Pose2::default());
        // A pair too far apart, or a jump no robot makes, gives no velocity; nor a slow turn.
        m.matched(s(2000), 0.0, Pose2::new(1.0, 1.0, 0.1));
        assert_eq!(m.twist_at(s(2100), &guess(0.1)), Pose2::default());
        m.matched(s(2100), 0.0, Pose2::new(1.5, 1.0, 0.1));
        assert_eq!(m.twist_at(s(2200), &guess(0.1)), Pose2::default());
        m.matched(s(2200), 0.0, Pose2::new(1.5, 1.0, 0.102));
        assert_eq!(m.twist_at(s(2300), &guess(0.102)), Pose2::default());
        m.forget();
        assert_eq!(m.twist_at(s(2300), &guess(0.0)), Pose2::default());
    }
}
