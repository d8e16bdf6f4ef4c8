//! rt-loop's model poses over the last seconds, to look up the model pose at a scan's stamp: the
//! ICP initial guess (design.md, "Dead-time compensation"; thesis §8: the model "also serves as
//! the initial guess for the next ICP").

use std::collections::VecDeque;

use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

/// A bounded, time-ordered history of model poses.
#[derive(Debug, Clone)]
pub struct OdomHistory {
    poses: VecDeque<(Stamp, Pose2)>,
    span_ns: u64,
}

impl OdomHistory {
    /// Keeps `span_s` seconds of poses.
    pub fn new(span_s: f64) -> OdomHistory {
        OdomHistory { poses: VecDeque::with_capacity(4096), span_ns: (span_s * 1e9) as u64 }
    }

    /// Adds a pose; out-of-order and non-finite poses are ignored (returns false).
    pub fn push(&mut self, stamp: Stamp, pose: Pose2) -> bool {
        if !pose.is_finite() || self.poses.back().is_some_and(|(last, _)| stamp <= *last) {
            return false;
        }
        self.poses.push_back((stamp, pose));
        while self.poses.front().is_some_and(|(first, _)| stamp.nanos_since(*first) > self.span_ns) {
            self.poses.pop_front();
        }
        true
    }

    /// Forgets everything (rt-loop restarted, or the model was reset).
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// The newest pose.
    pub fn latest(&self) -> Option<(Stamp, Pose2)> {
        self.poses.back().copied()
    }

    /// The pose at `stamp`, linearly interpolated (heading along the shorter arc). Before the
    /// oldest pose: `None`. After the newest: the newest, if it is at most `max_extrapolation_s`
    /// older than `stamp`, else `None`.
    pub fn at(&self, stamp: Stamp, max_extrapolation_s: f64) -> Option<Pose2> {
        let (first, _) = *self.poses.front()?;
        let (last, last_pose) = *self.poses.back()?;
        if stamp < first {
            return None;
        }
        if stamp >= last {
            return (stamp.secs_since(last) <= max_extrapolation_s).then_some(last_pose);
        }
        let i = self.poses.partition_point(|(s, _)| *s <= stamp);
        let (s0, p0) = self.poses[i - 1];
        let (s1, p1) = self.poses[i];
        let f = stamp.secs_since(s0) / s1.secs_since(s0);
        Some(Pose2::new(
            p0.x + f * (p1.x - p0.x),
            p0.y + f * (p1.y - p0.y),
            wrap_angle(p0.theta + f * wrap_angle(p1.theta - p0.theta)),
        ))
    }

    /// The ICP guess for a scan at `stamp` when the last accepted match placed the robot at
    /// `fix` at `fix_stamp`: that fix moved by the model's motion from `fix_stamp` to `stamp`
    /// (`fix ∘ model(fix_stamp)⁻¹ ∘ model(stamp)`). Not the model pose itself: the model is the
    /// kinematic reference the plant follows (thesis §8), ahead of it by the plant's lag and
    /// slip while turning, and only its *motion* over one scan interval is close to the plant's.
    /// `None` when either stamp is outside the history (see [`OdomHistory::at`]).
    pub fn guess(&self, stamp: Stamp, fix_stamp: Stamp, fix: Pose2, max_extrapolation_s: f64) -> Option<Pose2> {
        let then = self.at(fix_stamp, max_extrapolation_s)?;
        let now = self.at(stamp, max_extrapolation_s)?;
        let moved = fix.compose(&then.inverse().compose(&now));
        Some(Pose2::new(moved.x, moved.y, wrap_angle(moved.theta)))
    }

    /// The tracking ICP guess for a scan at `stamp` (what `perception run` uses): the newest
    /// accepted match `fix` (its scan's stamp and pose) moved by the model's motion since
    /// ([`OdomHistory::guess`]); without a fix inside the history (the first scan after an
    /// initial pose or a global reset, which also clear the history) the model pose at `stamp`.
    ///
    /// Measured on soak seed 1 run 12 (main, issues 13/17): while turning in place at a median
    /// 0.17 rad/s the model pose at the stamp lay a median 0.096 rad (p90 0.153) from the truth,
    /// the moved fix 0.016 (p90 0.025); while driving 29 mm against 5 mm.
    pub fn tracking_guess(&self, stamp: Stamp, fix: Option<(Stamp, Pose2)>, max_extrapolation_s: f64) -> Option<Pose2> {
        fix.and_then(|(fix_stamp, pose)| self.guess(stamp, fix_stamp, pose, max_extrapolation_s)).or_else(|| self.at(stamp, max_extrapolation_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(ms: u64) -> Stamp {
        Stamp::from_nanos(ms * 1_000_000)
    }

    #[test]
    fn interpolates_between_poses_and_across_pi() {
        let mut h = OdomHistory::new(2.0);
        assert!(h.push(s(1000), Pose2::new(0.0, 0.0, 3.0)));
        assert!(h.push(s(1100), Pose2::new(1.0, 2.0, -3.0)));
        let p = h.at(s(1050), 0.0).unwrap();
        assert!((p.x - 0.5).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12);
        // 3.0 → −3.0 is a 0.283 rad turn through π, not 6 rad the other way.
        assert!((wrap_angle(p.theta - std::f64::consts::PI)).abs() < 1e-9, "{}", p.theta);
        assert_eq!(h.at(s(999), 0.0), None);
        assert_eq!(h.at(s(1150), 0.1), Some(Pose2::new(1.0, 2.0, -3.0)));
        assert_eq!(h.at(s(1300), 0.1), None);
    }

    #[test]
    fn the_guess_is_the_fix_moved_by_the_models_motion() {
        // The model turns at 0.6 rad/s but is 0.1 rad ahead of the fix at 1.0 s: the guess for
        // 1.1 s is the fix turned by the model's 0.06 rad, not the model's own heading.
        let mut h = OdomHistory::new(2.0);
        for ms in (900..=1150).step_by(10) {
            let t = (ms as f64 - 900.0) * 1e-3;
            h.push(s(ms), Pose2::new(1.0, 2.0, 0.6 * t));
        }
        let fix = Pose2::new(1.0, 2.0, 0.06 - 0.1);
        let g = h.tracking_guess(s(1100), Some((s(1000), fix)), 0.25).unwrap();
        assert!((g.theta - (fix.theta + 0.06)).abs() < 1e-9 && (g.x - 1.0).abs() < 1e-9, "{g:?}");
        // Driving: the model's forward step is taken along the fix's heading.
        let mut h = OdomHistory::new(2.0);
        h.push(s(1000), Pose2::new(5.0, 0.0, 0.0));
        h.push(s(1100), Pose2::new(5.1, 0.0, 0.0));
        let g = h.tracking_guess(s(1100), Some((s(1000), Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2))), 0.25).unwrap();
        assert!(g.x.abs() < 1e-9 && (g.y - 0.1).abs() < 1e-9, "{g:?}");
        // A fix older than the history (cleared after a reset): the model pose.
        assert_eq!(h.tracking_guess(s(1100), Some((s(500), Pose2::default())), 0.25), Some(Pose2::new(5.1, 0.0, 0.0)));
        assert_eq!(h.tracking_guess(s(1050), None, 0.25), h.at(s(1050), 0.25));
    }

    #[test]
    fn keeps_only_its_span_and_rejects_out_of_order() {
        let mut h = OdomHistory::new(1.0);
        for ms in (0..3000).step_by(10) {
            h.push(s(ms + 1), Pose2::new(ms as f64, 0.0, 0.0));
        }
        assert_eq!(h.at(s(1500), 0.0), None);
        assert!(h.at(s(2500), 0.0).is_some());
        assert!(!h.push(s(5), Pose2::default()));
        assert!(!h.push(s(4000), Pose2::new(f64::NAN, 0.0, 0.0)));
    }
}
