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
