//! The motor plant (thesis §1–§3): PWM duty → motor speed (inverse duty equation) → wheel speed
//! through a first-order lag → floor motion through a speed-dependent efficiency (Table 6-1) and a
//! lateral drift → the true pose, integrated. Encoders count the motor's turns (255 pulses per
//! motor turn, gear i), i.e. the wheel motion *before* the floor losses, as the thesis found.
//! A plain struct stepped with `step(dt)`; no clock, no I/O.

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use shared_types::config::robot::Drive;
use shared_types::config::RobotConfig;
use shared_types::Pose2;

use crate::efficiency::{duty_to_wheel_speed, EfficiencyCurve};
use crate::scenario::{OnDutyTimeout, PlantConfig};

/// The plant's state after a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantState {
    /// Time since the plant started (s).
    pub t: f64,
    /// True pose of `base` in `map`.
    pub pose: Pose2,
    /// True forward speed (m/s).
    pub v: f64,
    /// True yaw rate (rad/s).
    pub omega: f64,
    /// Duties being applied (left, right).
    pub duties: (f64, f64),
    /// Cumulative encoder pulses (left, right), positive forward.
    pub pulses: (i64, i64),
}

/// Motor plant of the differential drive.
#[derive(Debug, Clone)]
pub struct Plant {
    drive: Drive,
    track_m: f64,
    time_constant_s: f64,
    efficiency: EfficiencyCurve,
    duty_timeout_s: f64,
    on_timeout: OnDutyTimeout,
    /// Lateral drift per metre of forward travel, drawn once per run ("no pattern", §3).
    lateral_per_m: f64,
    t: f64,
    last_command_t: f64,
    duties: (f64, f64),
    /// Lagged wheel speeds (m/s), the motors' actual rotation.
    wheel: (f64, f64),
    /// Encoder pulses with fractions (left, right).
    pulses: (f64, f64),
    pose: Pose2,
    v: f64,
    omega: f64,
}

impl Plant {
    /// A plant at `start`, at rest, with neutral duties. `seed` draws the run's lateral drift.
    pub fn new(robot: &RobotConfig, config: &PlantConfig, start: Pose2, seed: u64) -> Plant {
        let mut rng = StdRng::seed_from_u64(seed);
        let lateral_per_m = Normal::new(0.0, config.lateral_drift_per_m).map(|n| n.sample(&mut rng)).unwrap_or(0.0);
        Plant {
            drive: robot.drive.clone(),
            track_m: robot.geometry.track_m,
            time_constant_s: config.time_constant_s,
            efficiency: EfficiencyCurve::new(&robot.drive, &config.efficiency),
            duty_timeout_s: config.duty_timeout_s,
            on_timeout: config.on_duty_timeout,
            lateral_per_m,
            t: 0.0,
            last_command_t: 0.0,
            duties: (0.5, 0.5),
            wheel: (0.0, 0.0),
            pulses: (0.0, 0.0),
            pose: start,
            v: 0.0,
            omega: 0.0,
        }
    }

    /// Writes new duties (0…1; clamped, non-finite values ignored), as the pins would receive them.
    pub fn command(&mut self, duty_left: f64, duty_right: f64) {
        if duty_left.is_finite() && duty_right.is_finite() {
            self.duties = (duty_left.clamp(0.0, 1.0), duty_right.clamp(0.0, 1.0));
            self.last_command_t = self.t;
        }
    }

    /// The duties applied now: the last written, or neutral once the watchdog has fired.
    pub fn applied_duties(&self) -> (f64, f64) {
        let stale = self.t - self.last_command_t > self.duty_timeout_s;
        match (stale, self.on_timeout) {
            (true, OnDutyTimeout::Neutral) => (0.5, 0.5),
            _ => self.duties,
        }
    }

    /// Advances by `dt` seconds. Real-time safe (no allocation, no lock, no I/O).
    pub fn step(&mut self, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let (dl, dr) = self.applied_duties();
        let (cmd_l, cmd_r) = (duty_to_wheel_speed(&self.drive, dl), duty_to_wheel_speed(&self.drive, dr));
        // First-order lag, exact for a duty held over the step.
        let a = 1.0 - (-dt / self.time_constant_s).exp();
        let (old_l, old_r) = self.wheel;
        self.wheel = (old_l + a * (cmd_l - old_l), old_r + a * (cmd_r - old_r));
        let (mean_l, mean_r) = (0.5 * (old_l + self.wheel.0), 0.5 * (old_r + self.wheel.1));
        // Encoders: motor turns, 255 pulses each, i turns per wheel turn (thesis §3).
        let pulses_per_m = self.drive.encoder_pulses_per_motor_rev as f64 * self.drive.gear_ratio
            / (2.0 * std::f64::consts::PI * self.drive.wheel_radius_m);
        self.pulses.0 += mean_l * dt * pulses_per_m;
        self.pulses.1 += mean_r * dt * pulses_per_m;
        // Floor motion: Table 6-1 efficiency per wheel, then differential drive (thesis §1).
        let (floor_l, floor_r) = (mean_l * self.efficiency.at(mean_l), mean_r * self.efficiency.at(mean_r));
        self.v = 0.5 * (floor_l + floor_r);
        self.omega = (floor_r - floor_l) / self.track_m;
        let lateral = self.lateral_per_m * self.v;
        let heading = self.pose.theta + 0.5 * self.omega * dt;
        let (s, c) = heading.sin_cos();
        self.pose.x += (self.v * c - lateral * s) * dt;
        self.pose.y += (self.v * s + lateral * c) * dt;
        self.pose.theta = shared_types::geometry::wrap_angle(self.pose.theta + self.omega * dt);
        self.t += dt;
    }

    /// Sets the robot down at `pose` (a kidnap, [`crate::faults`]); the wheels keep turning as
    /// they were.
    pub fn teleport(&mut self, pose: Pose2) {
        self.pose = pose;
    }

    /// The state now.
    pub fn state(&self) -> PlantState {
        PlantState {
            t: self.t,
            pose: self.pose,
            v: self.v,
            omega: self.omega,
            duties: self.applied_duties(),
            pulses: (self.pulses.0.floor() as i64, self.pulses.1.floor() as i64),
        }
    }

    /// Metres per encoder pulse.
    pub fn metres_per_pulse(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.drive.wheel_radius_m / (self.drive.encoder_pulses_per_motor_rev as f64 * self.drive.gear_ratio)
    }

    /// The motors' wheel speeds now (m/s, left, right), before the floor losses.
    pub fn wheel_speeds(&self) -> (f64, f64) {
        self.wheel
    }

    /// The lag's time constant (s).
    pub fn time_constant_s(&self) -> f64 {
        self.time_constant_s
    }

    /// True when the wheels have (all but) stopped turning.
    pub fn at_rest(&self) -> bool {
        self.wheel.0.abs() < 1e-6 && self.wheel.1.abs() < 1e-6
    }
}
