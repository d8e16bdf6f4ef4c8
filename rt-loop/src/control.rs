//! The path-following PD of thesis §8: distance and heading error between the set point and
//! the pose the loop is closed on, each through a PD. Real-time safe: `Copy` state, arithmetic.

use shared_types::config::rt_loop::Control;
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

/// A derivative through a first-order low-pass (time constant `tau`).
#[derive(Debug, Clone, Copy, Default)]
struct FilteredDerivative {
    last: Option<f64>,
    rate: f64,
}

impl FilteredDerivative {
    fn update(&mut self, value: f64, dt: f64, tau: f64, wrap: bool) -> f64 {
        if let Some(last) = self.last {
            let delta = if wrap { wrap_angle(value - last) } else { value - last };
            let alpha = dt / (tau + dt);
            self.rate += alpha * (delta / dt - self.rate);
        }
        self.last = Some(value);
        self.rate
    }
}

/// Errors the PD saw in one cycle (for status and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Errors {
    /// Signed distance from the pose to the set point along the robot's heading, m.
    pub along_m: f64,
    /// Heading error θ_set − θ, rad.
    pub heading_rad: f64,
}

/// The two PD controllers.
#[derive(Debug, Clone, Copy)]
pub struct PathPd {
    kp_v: f64,
    kd_v: f64,
    kp_omega: f64,
    kd_omega: f64,
    tau: f64,
    lookahead_m: f64,
    d_along: FilteredDerivative,
    d_heading: FilteredDerivative,
}

impl PathPd {
    /// Gains from `[control]`.
    pub fn new(c: &Control) -> PathPd {
        PathPd {
            kp_v: c.kp_v,
            kd_v: c.kd_v,
            kp_omega: c.kp_omega,
            kd_omega: c.kd_omega,
            tau: c.derivative_filter_s,
            lookahead_m: c.heading_lookahead_m,
            d_along: FilteredDerivative::default(),
            d_heading: FilteredDerivative::default(),
        }
    }

    /// How far ahead of the set point θ_set aims.
    pub fn lookahead_m(&self) -> f64 {
        self.lookahead_m
    }

    /// Forgets the derivative history (after a stop or a state change).
    pub fn reset(&mut self) {
        self.d_along = FilteredDerivative::default();
        self.d_heading = FilteredDerivative::default();
    }

    /// (v, ω) requested for one cycle. `set_point` is where the robot should be; `aim` is the
    /// path point θ_set points at; `tangent` is the path heading, used when `aim` is too close
    /// to define a direction. Distance error: `s_diff` of thesis §8, signed along the heading so
    /// the robot backs up when ahead of the set point.
    pub fn update(&mut self, pose: Pose2, set_point: (f64, f64), aim: (f64, f64), tangent: f64, dt: f64) -> (f64, f64, Errors) {
        let (s, c) = pose.theta.sin_cos();
        let along = c * (set_point.0 - pose.x) + s * (set_point.1 - pose.y);
        let (ax, ay) = (aim.0 - pose.x, aim.1 - pose.y);
        let theta_set = if ax.hypot(ay) > 0.25 * self.lookahead_m { ay.atan2(ax) } else { tangent };
        let heading = wrap_angle(theta_set - pose.theta);
        let d_along = self.d_along.update(along, dt, self.tau, false);
        let d_heading = self.d_heading.update(heading, dt, self.tau, true);
        let v = self.kp_v * along + self.kd_v * d_along;
        let omega = self.kp_omega * heading + self.kd_omega * d_heading;
        (v, omega, Errors { along_m: along, heading_rad: heading })
    }
}

/// Go-to-point for the last centimetres, once the path is used up: a differential drive cannot
/// remove a sideways error by driving along the path (the PD's along-track error is then zero), so
/// it turns to face the goal (or its back, when the goal is behind), then drives straight onto it.
/// P gains are the PD's; the caller's limiter bounds the result.
pub fn approach(pose: Pose2, goal: (f64, f64), kp_v: f64, kp_omega: f64) -> (f64, f64) {
    let (dx, dy) = (goal.0 - pose.x, goal.1 - pose.y);
    let distance = dx.hypot(dy);
    let bearing = wrap_angle(dy.atan2(dx) - pose.theta);
    let (error, direction) = if bearing.abs() > std::f64::consts::FRAC_PI_2 {
        (wrap_angle(bearing + std::f64::consts::PI), -1.0)
    } else {
        (bearing, 1.0)
    };
    let v = if error.abs() < APPROACH_DRIVE_RAD { direction * kp_v * distance * error.cos() } else { 0.0 };
    (v, kp_omega * error)
}

/// Heading error below which [`approach`] drives (rad, 10°).
const APPROACH_DRIVE_RAD: f64 = 0.1745;

/// Turning on the spot towards `target` at up to `rate` (thesis §8 phases 1 and 3): ω = ±rate,
/// slowing near the target. Returns ω and whether the heading is within `tolerance`.
pub fn turn_towards(theta: f64, target: f64, rate: f64, tolerance: f64) -> (f64, bool) {
    let error = wrap_angle(target - theta);
    if error.abs() <= tolerance {
        return (0.0, true);
    }
    // The thesis turned at a constant ±rate (§8). At 10× its rate the wheels' lag carries the
    // robot past a 0.5° window and back for ever, so the last part slows down in proportion to
    // the error (never below a tenth of the rate, so it still arrives).
    let magnitude = (TURN_GAIN * error.abs()).clamp(0.1 * rate, rate);
    (magnitude.copysign(error), false)
}

/// Turn rate per radian of heading error near the target (1/s).
const TURN_GAIN: f64 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::config::rt_loop::ControlMode;

    fn control() -> Control {
        Control {
            mode: ControlMode::Dual,
            kp_v: 3.0,
            kd_v: 7.0,
            kp_omega: 1.0,
            kd_omega: 7.0,
            correction_gain: 1.0,
            heading_lookahead_m: 0.05,
            derivative_filter_s: 0.1,
            model_history_s: 4.0,
            use_encoders: false,
        }
    }

    #[test]
    fn approach_turns_first_then_drives_onto_the_goal() {
        // Goal 1 cm to the left: turn (ω > 0), do not drive yet.
        let (v, w) = approach(Pose2::default(), (0.0, 0.01), 3.0, 1.0);
        assert_eq!(v, 0.0);
        assert!(w > 0.0);
        // Goal 1 cm ahead: drive forward at kp_v · d, no turn.
        let (v, w) = approach(Pose2::default(), (0.01, 0.0), 3.0, 1.0);
        assert!((v - 0.03).abs() < 1e-12 && w.abs() < 1e-12);
        // Goal 1 cm behind: back onto it rather than turn round.
        let (v, w) = approach(Pose2::default(), (-0.01, 0.0), 3.0, 1.0);
        assert!((v + 0.03).abs() < 1e-12 && w.abs() < 1e-9);
    }

    #[test]
    fn proportional_terms_on_first_cycle() {
        let mut pd = PathPd::new(&control());
        // Set point 1 cm ahead, aim 6 cm ahead and 1 cm left: v = 3·0.01, ω = 1·atan2(0.01, 0.06).
        let (v, w, e) = pd.update(Pose2::default(), (0.01, 0.0), (0.06, 0.01), 0.0, 0.001);
        assert!((v - 0.03).abs() < 1e-12 && (w - 0.01f64.atan2(0.06)).abs() < 1e-12, "{v} {w}");
        assert!((e.along_m - 0.01).abs() < 1e-12);
        // Set point behind the robot: negative v.
        let (v, _, _) = pd.update(Pose2::new(0.02, 0.0, 0.0), (0.01, 0.0), (0.06, 0.0), 0.0, 0.001);
        assert!(v < 0.0);
    }

    #[test]
    fn turning_picks_the_short_way_and_stops_within_tolerance() {
        assert_eq!(turn_towards(0.0, 1.0, 0.04, 0.087), (0.04, false));
        assert_eq!(turn_towards(3.0, -3.0, 0.04, 0.087), (0.04, false), "across ±π");
        assert_eq!(turn_towards(0.0, -1.0, 0.05, 0.017), (-0.05, false));
        assert_eq!(turn_towards(0.0, 0.05, 0.04, 0.087), (0.0, true));
        // Near the target at a fast rate: slower in proportion, but at least a tenth of the rate.
        assert_eq!(turn_towards(0.0, 0.05, 0.5, 0.0087), (0.1, false));
        assert_eq!(turn_towards(0.0, -0.01, 0.5, 0.0087), (-0.05, false));
    }
}
