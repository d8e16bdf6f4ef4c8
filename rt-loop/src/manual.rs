//! Driving by hand (issue 12): the latest teleop command, its deadman and the too-close rule.
//! Plain data; the controller passes the cycle's `now`. Real-time safe: `Copy` state and
//! arithmetic only.
//!
//! The request it gives goes through the same [`crate::limits::Limiter`] as a run's, so the
//! configured speed and acceleration limits apply to teleop exactly as to path following.

use shared_types::Stamp;

/// Teleop speeds larger than this are not a typing slip but a broken sender (m/s, rad/s): no
/// robot of this kind goes 10 m/s or turns 10 rad/s. Smaller requests are clamped by the limits.
const MAX_REQUEST: f64 = 10.0;

/// The newest teleop request and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Teleop {
    deadman_ns: u64,
    linear_mps: f64,
    angular_radps: f64,
    /// When the newest teleop command reached the controller (zero: none yet).
    received: Stamp,
}

impl Teleop {
    /// No request yet; `deadman_s` is `[manual] deadman_s`.
    pub fn new(deadman_s: f64) -> Teleop {
        Teleop { deadman_ns: Stamp::from_secs_f64(deadman_s).nanos, linear_mps: 0.0, angular_radps: 0.0, received: Stamp::ZERO }
    }

    /// Whether a request is usable: finite and not absurd. A rejected one is counted by the
    /// controller and never drives.
    pub fn valid(linear_mps: f64, angular_radps: f64) -> bool {
        linear_mps.is_finite() && angular_radps.is_finite() && linear_mps.abs() <= MAX_REQUEST && angular_radps.abs() <= MAX_REQUEST
    }

    /// Takes a request received at `now` (call only with [`Teleop::valid`] values).
    pub fn set(&mut self, now: Stamp, linear_mps: f64, angular_radps: f64) {
        self.linear_mps = linear_mps;
        self.angular_radps = angular_radps;
        self.received = now;
    }

    /// Forgets the request: leaving Manual must never leave a speed behind for the next entry.
    pub fn clear(&mut self) {
        self.linear_mps = 0.0;
        self.angular_radps = 0.0;
        self.received = Stamp::ZERO;
    }

    /// The deadman: true when no request arrived for longer than `deadman_s` (whole
    /// nanoseconds, so "no command for 0.3 s" means exactly that).
    pub fn expired(&self, now: Stamp) -> bool {
        self.received.is_zero() || now.nanos_since(self.received) > self.deadman_ns
    }

    /// The (v, ω) to hand to the limiter. With `too_close` (perception's verdict: something is
    /// inside the footprint + margin) forward motion is refused: the URG sees ±120° around the
    /// heading, so whatever it flags lies ahead or beside, and driving forward could only close
    /// in on it. Backing away and turning on the spot stay allowed so the operator can get the
    /// robot out; a turn on the spot keeps `base` where it is (thesis §2: driven wheels on
    /// one axle).
    ///
    /// With `turn_blocked` set for a direction (perception's `TURN_LEFT_BLOCKED`,
    /// `TURN_RIGHT_BLOCKED`: something where a turn that way would sweep the footprint, issue
    /// 17) a turn that way is cut to an arc no tighter than `reach` (|ω| ≤ |v|/reach, the
    /// farthest corner from `base`): a turn on the spot that way is refused, driving or
    /// backing straight out and turning the other way stay allowed.
    pub fn request(&self, too_close: bool, turn_blocked: [bool; 2], reach: f64) -> (f64, f64) {
        let v = if too_close { self.linear_mps.min(0.0) } else { self.linear_mps };
        let cap = if reach > 0.0 { v.abs() / reach } else { 0.0 };
        let mut omega = self.angular_radps;
        if turn_blocked[0] {
            omega = omega.min(cap);
        }
        if turn_blocked[1] {
            omega = omega.max(-cap);
        }
        (v, omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadman_counts_from_the_newest_request() {
        let mut t = Teleop::new(0.3);
        assert!(t.expired(Stamp::from_secs_f64(1.0)), "no request yet");
        t.set(Stamp::from_secs_f64(1.0), 0.1, 0.2);
        assert!(!t.expired(Stamp::from_secs_f64(1.3)));
        assert!(t.expired(Stamp::from_secs_f64(1.300_000_001)));
        t.set(Stamp::from_secs_f64(1.2), 0.1, 0.2);
        assert!(!t.expired(Stamp::from_secs_f64(1.45)));
        t.clear();
        assert!(t.expired(Stamp::from_secs_f64(1.45)));
        assert_eq!(t.request(false, [false; 2], 0.31), (0.0, 0.0));
    }

    #[test]
    fn too_close_refuses_forward_motion_only() {
        let mut t = Teleop::new(0.3);
        t.set(Stamp::from_secs_f64(1.0), 0.1, 0.5);
        assert_eq!(t.request(false, [false; 2], 0.31), (0.1, 0.5));
        assert_eq!(t.request(true, [false; 2], 0.31), (0.0, 0.5));
        t.set(Stamp::from_secs_f64(1.0), -0.1, 0.0);
        assert_eq!(t.request(true, [false; 2], 0.31), (-0.1, 0.0));
    }

    #[test]
    fn turn_blocked_refuses_turns_that_way_on_the_spot_not_straight_motion() {
        let mut t = Teleop::new(0.3);
        t.set(Stamp::from_secs_f64(1.0), 0.0, 0.5);
        assert_eq!(t.request(false, [true, false], 0.31), (0.0, 0.0), "a left turn on the spot is refused");
        assert_eq!(t.request(false, [false, true], 0.31), (0.0, 0.5), "only the blocked way is refused");
        t.set(Stamp::from_secs_f64(1.0), -0.1, 0.0);
        assert_eq!(t.request(true, [true, true], 0.31), (-0.1, 0.0), "backing straight out stays allowed");
        t.set(Stamp::from_secs_f64(1.0), 0.2, -2.0);
        let (v, w) = t.request(false, [false, true], 0.25);
        assert!((v - 0.2).abs() < 1e-12 && (w + 0.8).abs() < 1e-12, "arc cut to radius ≥ reach: {w}");
    }

    #[test]
    fn absurd_or_non_finite_requests_are_invalid() {
        assert!(Teleop::valid(0.2, -1.0));
        assert!(!Teleop::valid(f64::NAN, 0.0));
        assert!(!Teleop::valid(0.0, f64::INFINITY));
        assert!(!Teleop::valid(11.0, 0.0));
    }
}
