//! The model pose and its history: the integral of v, ω plus the dual loop's correction
//! (thesis §8, "model-based dual loop"). Real-time safe after [`Model::new`]: the ring is
//! allocated once and never grows.

use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

/// One cycle of history: where the model was, and how much correction had been applied by then.
#[derive(Debug, Clone, Copy, Default)]
struct Entry {
    stamp: Stamp,
    pose: Pose2,
    /// Cumulative correction (x, y, θ) applied to the model up to `stamp`.
    corrected: [f64; 3],
}

/// Why a pose fix was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixRejection {
    /// The scan stamp lies outside the ring (older than the history, or in the future).
    OutsideHistory,
    /// Laser and model disagree by more than the outlier bound.
    Jump,
}

/// The model pose, its ring of past poses and the pending correction.
#[derive(Debug)]
pub struct Model {
    pose: Pose2,
    ring: Box<[Entry]>,
    /// Next slot to write.
    head: usize,
    /// Valid entries.
    len: usize,
    /// Correction still to be fed in (x, y, θ), thesis §8's P correction input.
    pending: [f64; 3],
    /// Correction fed in so far.
    corrected: [f64; 3],
    gain: f64,
    max_jump_m: f64,
}

impl Model {
    /// A model at `pose` with room for `capacity` cycles of history (allocates; configure only).
    pub fn new(pose: Pose2, capacity: usize, correction_gain: f64, max_jump_m: f64) -> Model {
        Model {
            pose,
            ring: vec![Entry::default(); capacity.max(2)].into_boxed_slice(),
            head: 0,
            len: 0,
            pending: [0.0; 3],
            corrected: [0.0; 3],
            gain: correction_gain,
            max_jump_m,
        }
    }

    /// The model pose now.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The correction not yet fed in: (distance m, |heading| rad).
    pub fn pending(&self) -> (f64, f64) {
        (self.pending[0].hypot(self.pending[1]), self.pending[2].abs())
    }

    /// Places the model (operator's initial pose, thesis §8); forgets history and pending
    /// corrections, which belonged to the old placement.
    pub fn set_pose(&mut self, pose: Pose2) {
        self.pose = pose;
        self.len = 0;
        self.head = 0;
        self.pending = [0.0; 3];
    }

    /// Replaces the model pose outright with a laser pose valid at `scan_stamp` (a global
    /// relocalisation, issue 13; not the P correction, which would drive the robot along the
    /// jump): the pose now is the laser pose moved by what the model did since `scan_stamp`.
    /// History and pending corrections belonged to the old belief and are forgotten. Returns
    /// the new pose. Real-time safe: arithmetic only.
    pub fn reset_at(&mut self, scan_stamp: Stamp, laser: Pose2) -> Pose2 {
        let now = match self.at(scan_stamp) {
            Some((then, _)) => laser.compose(&then.inverse().compose(&self.pose)),
            None => laser,
        };
        self.set_pose(Pose2::new(now.x, now.y, wrap_angle(now.theta)));
        self.pose
    }

    /// Advances the model by one cycle of `dt` seconds with body speeds (v, ω) and feeds the
    /// fraction `gain·dt` of the pending correction in (thesis §8: the P correction's output is
    /// added to what is integrated), then records the pose at `stamp`.
    pub fn integrate(&mut self, stamp: Stamp, v: f64, omega: f64, dt: f64) {
        let mid_theta = self.pose.theta + 0.5 * omega * dt;
        let fraction = (self.gain * dt).min(1.0);
        let step = [self.pending[0] * fraction, self.pending[1] * fraction, self.pending[2] * fraction];
        for ((pending, corrected), step) in self.pending.iter_mut().zip(&mut self.corrected).zip(step) {
            *pending -= step;
            *corrected += step;
        }
        self.pose = Pose2::new(
            self.pose.x + v * mid_theta.cos() * dt + step[0],
            self.pose.y + v * mid_theta.sin() * dt + step[1],
            wrap_angle(self.pose.theta + omega * dt + step[2]),
        );
        self.record(stamp);
    }

    /// Records the current pose at `stamp` without moving (cycles with the motors neutral).
    pub fn record(&mut self, stamp: Stamp) {
        self.ring[self.head] = Entry { stamp, pose: self.pose, corrected: self.corrected };
        self.head = (self.head + 1) % self.ring.len();
        self.len = (self.len + 1).min(self.ring.len());
    }

    fn entry(&self, age: usize) -> Entry {
        let n = self.ring.len();
        self.ring[(self.head + n - 1 - age) % n]
    }

    /// The model pose at `stamp`, interpolated between the two cycles around it, with the
    /// correction applied by then; `None` outside the history.
    fn at(&self, stamp: Stamp) -> Option<(Pose2, [f64; 3])> {
        if self.len == 0 || stamp > self.entry(0).stamp || stamp < self.entry(self.len - 1).stamp {
            return None;
        }
        // Binary search over ages: entries get older with age.
        let (mut newer, mut older) = (0usize, self.len - 1);
        while older - newer > 1 {
            let mid = (newer + older) / 2;
            if self.entry(mid).stamp >= stamp {
                newer = mid;
            } else {
                older = mid;
            }
        }
        let (a, b) = (self.entry(older), self.entry(newer));
        let span = b.stamp.nanos_since(a.stamp);
        let f = if span == 0 { 1.0 } else { stamp.nanos_since(a.stamp) as f64 / span as f64 };
        let pose = Pose2::new(
            a.pose.x + f * (b.pose.x - a.pose.x),
            a.pose.y + f * (b.pose.y - a.pose.y),
            wrap_angle(a.pose.theta + f * wrap_angle(b.pose.theta - a.pose.theta)),
        );
        let mut corrected = [0.0; 3];
        for (k, c) in corrected.iter_mut().enumerate() {
            *c = a.corrected[k] + f * (b.corrected[k] - a.corrected[k]);
        }
        Some((pose, corrected))
    }

    /// The model pose at a past `stamp` (what perception should use as ICP guess), if in history.
    pub fn pose_at(&self, stamp: Stamp) -> Option<Pose2> {
        self.at(stamp).map(|(pose, _)| pose)
    }

    /// Takes a laser pose valid at `scan_stamp` (thesis §8, dead-time element): the error
    /// laser − model(scan_stamp), less the correction already fed in since `scan_stamp`, becomes
    /// the pending correction. Replacing (not adding) is right because the new error already
    /// contains whatever of the previous correction had not been applied at `scan_stamp`.
    pub fn apply_fix(&mut self, scan_stamp: Stamp, laser: Pose2) -> Result<[f64; 3], FixRejection> {
        let (then, corrected_then) = self.at(scan_stamp).ok_or(FixRejection::OutsideHistory)?;
        let error = [laser.x - then.x, laser.y - then.y, wrap_angle(laser.theta - then.theta)];
        if error[0].hypot(error[1]) > self.max_jump_m {
            return Err(FixRejection::Jump);
        }
        for (k, pending) in self.pending.iter_mut().enumerate() {
            *pending = error[k] - (self.corrected[k] - corrected_then[k]);
        }
        Ok(error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn integrates_and_interpolates_history() {
        let mut m = Model::new(Pose2::new(0.0, 0.0, 0.0), 2000, 1.0, 0.5);
        for k in 1..=1000u64 {
            m.integrate(Stamp::from_nanos(k * MS), 0.02, 0.0, 0.001);
        }
        assert!((m.pose().x - 0.02).abs() < 1e-9);
        let half = m.pose_at(Stamp::from_nanos(500 * MS + MS / 2)).unwrap();
        assert!((half.x - 0.01001).abs() < 1e-9, "{half:?}");
        assert_eq!(m.pose_at(Stamp::from_nanos(2000 * MS)), None);
        assert_eq!(m.pose_at(Stamp::from_nanos(MS / 2)), None);
    }

    #[test]
    fn ring_overwrites_oldest() {
        let mut m = Model::new(Pose2::default(), 100, 1.0, 0.5);
        for k in 1..=250u64 {
            m.integrate(Stamp::from_nanos(k * MS), 0.0, 0.1, 0.001);
        }
        assert!(m.pose_at(Stamp::from_nanos(150 * MS)).is_none());
        assert!(m.pose_at(Stamp::from_nanos(151 * MS)).is_some());
    }

    #[test]
    fn fix_is_fed_in_once_even_when_late() {
        // Model stands still at 0; truth is at x = 0.1. A fix for an old scan arrives, then a
        // second one for a scan taken while the first correction was half applied: the total
        // correction must still be 0.1, not 0.1 + what was already applied.
        let mut m = Model::new(Pose2::default(), 4000, 1.0, 0.5);
        let mut t = 0u64;
        for _ in 0..1000 {
            t += MS;
            m.record(Stamp::from_nanos(t));
        }
        m.apply_fix(Stamp::from_nanos(500 * MS), Pose2::new(0.1, 0.0, 0.0)).unwrap();
        for _ in 0..700 {
            t += MS;
            m.integrate(Stamp::from_nanos(t), 0.0, 0.0, 0.001);
        }
        let scan = Stamp::from_nanos(t - 300 * MS);
        m.apply_fix(scan, Pose2::new(0.1, 0.0, 0.0)).unwrap();
        for _ in 0..20_000 {
            t += MS;
            m.integrate(Stamp::from_nanos(t), 0.0, 0.0, 0.001);
        }
        assert!((m.pose().x - 0.1).abs() < 1e-6, "{:?}", m.pose());
    }

    #[test]
    fn a_reset_replaces_the_pose_and_adds_the_motion_since_the_scan() {
        // The model believes it drives along x from the origin; the scan at 0.5 s says it was
        // at (2, 3) facing +y then. It drove 0.01 m more since, so it is at (2, 3.01) now.
        let mut m = Model::new(Pose2::default(), 4000, 1.0, 0.5);
        for k in 1..=1000u64 {
            m.integrate(Stamp::from_nanos(k * MS), 0.02, 0.0, 0.001);
        }
        let now = m.reset_at(Stamp::from_nanos(500 * MS), Pose2::new(2.0, 3.0, std::f64::consts::FRAC_PI_2));
        assert!((now.x - 2.0).abs() < 1e-6 && (now.y - 3.01).abs() < 1e-6, "{now:?}");
        assert!((now.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert_eq!(m.pose(), now);
        assert_eq!(m.pending(), (0.0, 0.0), "no P correction along the jump");
        // A jump far beyond the outlier bound is taken (it is a reset), and the next fix is
        // judged against the new pose.
        m.record(Stamp::from_nanos(1001 * MS));
        assert!(m.apply_fix(Stamp::from_nanos(1001 * MS), Pose2::new(2.0, 3.02, std::f64::consts::FRAC_PI_2)).is_ok());
    }

    #[test]
    fn jumps_and_unknown_stamps_are_rejected() {
        let mut m = Model::new(Pose2::default(), 100, 1.0, 0.5);
        m.record(Stamp::from_nanos(MS));
        m.record(Stamp::from_nanos(2 * MS));
        assert_eq!(m.apply_fix(Stamp::from_nanos(MS), Pose2::new(1.0, 0.0, 0.0)), Err(FixRejection::Jump));
        assert_eq!(m.apply_fix(Stamp::from_nanos(9 * MS), Pose2::default()), Err(FixRejection::OutsideHistory));
    }
}
