//! The cycle's `update`: inputs in, duties out. Plain data, no I/O, no clock (the cycle passes
//! `now`), so the closed-loop tests drive it with simulated time. Real-time safe after
//! [`Controller::new`]: every method is arithmetic on preallocated state.

use shared_types::channels::EncoderCounts;
use shared_types::config::rt_loop::{ControlMode, Run, Safety as SafetyLimits};
use shared_types::config::{RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

use crate::control::{approach, turn_towards, PathPd};
use crate::kinematics::{Drive, WheelSpeeds};
use crate::limits::Limiter;
use crate::manual::Teleop;
use crate::model::Model;
use crate::state::{Event, Machine};
use crate::trajectory::Trajectory;

// The inputs (commands, plans, pose fixes, verdicts, encoders) and what their absence does
// (timeouts, deadman): a second `impl Controller`, split off for size (style.md, ~400 lines).
#[path = "controller_inputs.rs"]
mod inputs;

/// Time the plant needs to come to rest after neutral duties before a scan can confirm the
/// pose (the wheel lag is ~0.1 s, `plant.time_constant_s`), s.
const SETTLE_S: f64 = 0.2;
/// The model agrees with the laser when less than this correction is pending (m, rad).
const SETTLED_M: f64 = 0.002;
/// … and this heading correction (rad).
const SETTLED_RAD: f64 = 0.002;
/// Within this of the path's end, with the path used up, the robot drives straight to the goal
/// point ([`approach`]) instead of following the path (m).
const APPROACH_M: f64 = 0.1;
/// Encoder counts older than this are not used for the model (s).
const ENCODER_FRESH_S: f64 = 0.05;

/// What one cycle decided.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// Left wheel duty, 0…1 (0.5 neutral).
    pub duty_left: f64,
    /// Right wheel duty.
    pub duty_right: f64,
    /// Commanded forward speed after limits, m/s.
    pub v: f64,
    /// Commanded yaw rate after limits, rad/s.
    pub omega: f64,
}

/// Counters for `robot/status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Messages rejected as non-finite, out of range or unknown.
    pub rejected_inputs: u64,
    /// Pose fixes fed into the model.
    pub pose_fixes_applied: u64,
    /// Pose fixes dropped as outliers or outside the model history.
    pub pose_fixes_dropped: u64,
}

/// State machine, trajectory, model, PD, limits and kinematics, composed (thesis §8–§9).
#[derive(Debug)]
pub struct Controller {
    run: Run,
    safety: SafetyLimits,
    mode: ControlMode,
    use_encoders: bool,
    drive: Drive,
    machine: Machine,
    trajectory: Trajectory,
    model: Model,
    pd: PathPd,
    limiter: Limiter,
    /// The nominal cycle period (s): the limiter's step (see [`Controller::step`]).
    period_s: f64,
    /// Newest laser pose (the simple loop closes on it).
    laser: Option<Pose2>,
    heartbeat: Stamp,
    last_fix: Stamp,
    /// Scan stamp of the newest applied pose fix.
    last_fix_scan: Stamp,
    /// When the robot stopped to check a goal or final heading against the laser (zero: not).
    settle_since: Stamp,
    /// (kp_v, kp_omega) for the last centimetres.
    approach_gains: (f64, f64),
    driving_since: Stamp,
    goal: Option<Pose2>,
    encoder: Option<(EncoderCounts, WheelSpeeds)>,
    /// The newest teleop request (Manual, issue 12).
    teleop: Teleop,
    /// Perception's newest too-close verdict (Manual refuses forward motion under it).
    too_close: bool,
    /// Perception's newest `TURN_LEFT_BLOCKED`, `TURN_RIGHT_BLOCKED` flags: something where a
    /// turn that way would sweep the footprint (issue 17); such turns in place and tight arcs
    /// are refused.
    turn_blocked: [bool; 2],
    /// The farthest footprint corner from `base` (m): an arc whose radius is below it counts
    /// as a turn (see [`Controller::turn_direction`]).
    turn_reach_m: f64,
    /// Scan stamp of the newest too-close verdict (moving needs it fresh: reason `blind`).
    verdict_scan: Stamp,
    counters: Counters,
    output: Output,
    /// Dead reckoning (issue 18): distance the model drove since `dr_anchor` (the newest fix or
    /// drive start), and whether the cycle is driving on it (flagged and slowed).
    since_fix_m: f64,
    dr_anchor: Stamp,
    dead_reckoning: bool,
    /// (v, ω) caps while dead reckoning: the limits times `dead_reckoning_speed_factor`.
    dr_caps: (f64, f64),
}

impl Controller {
    /// A controller at rest in Waiting at `pose` (allocates the path buffer and model ring).
    pub fn new(cfg: &RtLoopConfig, robot: &RobotConfig, pose: Pose2) -> Controller {
        let drive = Drive::from_config(robot);
        let capacity = (cfg.control.model_history_s * cfg.cycle.rate_hz).ceil() as usize;
        Controller {
            run: cfg.run.clone(),
            safety: cfg.safety.clone(),
            mode: cfg.control.mode,
            use_encoders: cfg.control.use_encoders,
            drive,
            machine: Machine::default(),
            trajectory: Trajectory::new(cfg.run.hold_distance_m),
            model: Model::new(pose, capacity, cfg.control.correction_gain, cfg.safety.max_fix_jump_m),
            pd: PathPd::new(&cfg.control),
            limiter: Limiter::new(&cfg.limits, drive),
            period_s: 1.0 / cfg.cycle.rate_hz,
            laser: None,
            heartbeat: Stamp::ZERO,
            last_fix: Stamp::ZERO,
            last_fix_scan: Stamp::ZERO,
            settle_since: Stamp::ZERO,
            approach_gains: (cfg.control.kp_v, cfg.control.kp_omega),
            driving_since: Stamp::ZERO,
            goal: None,
            encoder: None,
            teleop: Teleop::new(cfg.manual.deadman_s),
            too_close: false,
            turn_blocked: [false; 2],
            turn_reach_m: {
                let g = &robot.geometry;
                let half = g.length_m / 2.0;
                (g.footprint_center_x_m - half).abs().max((g.footprint_center_x_m + half).abs()).hypot(g.width_m / 2.0)
            },
            verdict_scan: Stamp::ZERO,
            counters: Counters::default(),
            output: Output { duty_left: 0.5, duty_right: 0.5, v: 0.0, omega: 0.0 },
            since_fix_m: 0.0,
            dr_anchor: Stamp::ZERO,
            dead_reckoning: false,
            dr_caps: (cfg.limits.v_max_mps * cfg.safety.dead_reckoning_speed_factor, cfg.limits.omega_max_radps * cfg.safety.dead_reckoning_speed_factor),
        }
    }

    fn reject(&mut self) {
        self.counters.rejected_inputs += 1;
        self.machine.handle(Event::InvalidInput);
    }

    fn start_driving(&mut self, now: Stamp) {
        self.driving_since = now;
        self.settle_since = Stamp::ZERO;
        self.pd.reset();
    }

    /// Standing still at a goal or final heading the model says is reached: true once a scan
    /// taken after the robot came to rest has been matched and its correction fed in, so the
    /// model then agrees with the laser. The model alone lags the plant (which moves only 62–93 %
    /// of what is commanded, thesis §3) by up to a correction time constant; declaring the goal
    /// on it alone left the real robot centimetres and degrees short.
    fn settled(&mut self, now: Stamp) -> bool {
        if self.settle_since.is_zero() {
            self.settle_since = now;
        }
        let rest = self.settle_since.add_secs_f64(SETTLE_S);
        let (pending_m, pending_rad) = self.model.pending();
        let settled = self.last_fix_scan >= rest && pending_m <= SETTLED_M && pending_rad <= SETTLED_RAD;
        if settled {
            self.settle_since = Stamp::ZERO;
        }
        settled
    }

    /// The pose the path loop is closed on: the model (dual loop) or the laser (simple loop).
    fn actual(&self) -> Pose2 {
        match (self.mode, self.laser) {
            (ControlMode::Simple, Some(laser)) => laser,
            _ => self.model.pose(),
        }
    }

    /// Speed factor of this cycle: `dead_reckoning_speed_factor` while dead reckoning, else 1.
    fn speed_scale(&self) -> f64 {
        if self.dead_reckoning {
            self.safety.dead_reckoning_speed_factor
        } else {
            1.0
        }
    }

    /// [`shared_types::channels::status::status_flags`] bits of the current cycle.
    pub fn status_flags(&self) -> u8 {
        if self.dead_reckoning {
            shared_types::channels::status::status_flags::DEAD_RECKONING
        } else {
            0
        }
    }

    /// Distance (m) the model drove since the newest pose fix (or the drive's start).
    pub fn since_fix_m(&self) -> f64 {
        self.since_fix_m
    }

    /// The requested (v, ω) of the phase in force (thesis §8 phases 1–3).
    fn phase(&mut self, now: Stamp, dt: f64) -> (f64, f64) {
        let pose = self.actual();
        match self.machine.state() {
            RunState::Aligning => {
                let target = self.trajectory.align_heading();
                let (omega, aligned) = turn_towards(pose.theta, target, self.run.align_rate_radps, self.run.align_tolerance_rad);
                if aligned {
                    self.machine.handle(Event::Aligned);
                    self.pd.reset();
                }
                (0.0, omega)
            }
            RunState::Following => {
                self.trajectory.advance(dt * self.speed_scale(), pose);
                let (ex, ey) = self.trajectory.end();
                if self.trajectory.finished() && (ex - pose.x).hypot(ey - pose.y) <= self.run.goal_tolerance_m {
                    // Stand still until the laser confirms; if the corrected model then lies
                    // outside the tolerance, the PD drives on to the end point.
                    if self.settled(now) {
                        let pose = self.actual();
                        if (ex - pose.x).hypot(ey - pose.y) <= self.run.goal_tolerance_m {
                            self.machine.handle(Event::GoalReached);
                        }
                    }
                    return (0.0, 0.0);
                }
                self.settle_since = Stamp::ZERO;
                if self.trajectory.finished() && (ex - pose.x).hypot(ey - pose.y) <= APPROACH_M {
                    // The last centimetres, e.g. after the laser moved the model sideways.
                    return approach(pose, (ex, ey), self.approach_gains.0, self.approach_gains.1);
                }
                let set_point = self.trajectory.set_point();
                let aim = self.trajectory.lookahead(self.pd.lookahead_m());
                let (v, omega, _) = self.pd.update(pose, set_point, aim, self.trajectory.tangent(), dt);
                (v, omega)
            }
            RunState::FinalTurn => {
                let (_, theta_end) = self.trajectory.headings();
                let (omega, done) = turn_towards(pose.theta, theta_end, self.run.final_turn_rate_radps, self.run.final_tolerance_rad);
                if !done {
                    self.settle_since = Stamp::ZERO;
                    return (0.0, omega);
                }
                if self.settled(now) {
                    let (_, still_done) = turn_towards(self.actual().theta, theta_end, self.run.final_turn_rate_radps, self.run.final_tolerance_rad);
                    if still_done {
                        self.machine.handle(Event::FinalAligned);
                    }
                }
                (0.0, 0.0)
            }
            RunState::Manual => self.teleop.request(self.too_close, self.turn_blocked, self.turn_reach_m),
            RunState::Waiting | RunState::Blocked | RunState::Done | RunState::Fault => (0.0, 0.0),
        }
    }

    /// One cycle at `now`, `dt` seconds after the previous one, after this cycle's inputs were
    /// passed in. `dt` is the time that really passed (the cycle passes the gap between wake
    /// stamps, bounded): after skipped deadlines the model, the trajectory's set point and the
    /// PD's derivatives advance by it, so a stall does not leave the model behind the robot,
    /// which drove on with the held duties all along (thesis §8: the model is the integral of
    /// what the wheels were told). The limiter alone steps by the nominal period: the duties
    /// were held through the gap, so allowing `a_max · dt` at once would be a step the wheels
    /// feel in one cycle.
    pub fn step(&mut self, now: Stamp, dt: f64) -> Output {
        // First the model: the last cycle's output drove the wheels for the `dt` up to `now`.
        let encoder_speeds = match self.encoder {
            Some((counts, speeds)) if self.use_encoders && now.secs_since(counts.stamp) <= ENCODER_FRESH_S => Some(speeds),
            _ => None,
        };
        let last = self.output;
        let (model_v, model_omega) = encoder_speeds.map_or((last.v, last.omega), |w| self.drive.body_from_wheels(w));
        self.model.integrate(now, model_v, model_omega, dt);
        self.since_fix_m += model_v.abs() * dt;
        self.check_timeouts(now);
        self.check_deadman(now);
        let (v_req, omega_req) = self.phase(now, dt);
        let (v_req, omega_req) = if self.dead_reckoning {
            // The set point already moves slower (`phase`); the caps keep the PD's catch-up
            // from driving faster than the slowed speed.
            (v_req.clamp(-self.dr_caps.0, self.dr_caps.0), omega_req.clamp(-self.dr_caps.1, self.dr_caps.1))
        } else {
            (v_req, omega_req)
        };
        let (v, omega) = if self.drives() {
            self.limiter.apply(v_req, omega_req, self.period_s)
        } else {
            // Thesis §2: on stop, fault or end the duty is exactly 0.5, at once.
            self.limiter.reset();
            (0.0, 0.0)
        };
        let wheels = self.drive.wheels_from_body(v, omega);
        self.output = if self.drives() {
            Output {
                duty_left: self.drive.duty_from_wheel_speed(wheels.left),
                duty_right: self.drive.duty_from_wheel_speed(wheels.right),
                v,
                omega,
            }
        } else {
            Output { duty_left: 0.5, duty_right: 0.5, v: 0.0, omega: 0.0 }
        };
        self.output
    }

    /// Whether this state drives the wheels: a run's phases, and Manual.
    fn drives(&self) -> bool {
        self.machine.state().is_moving() || self.machine.state() == RunState::Manual
    }

    /// The state now.
    pub fn state(&self) -> RunState {
        self.machine.state()
    }

    /// Why the last stop or fault happened (`status::reason`).
    pub fn reason(&self) -> u32 {
        self.machine.reason()
    }

    /// Times Blocked was entered.
    pub fn stops(&self) -> u32 {
        self.machine.stops()
    }

    /// The model pose now.
    pub fn model_pose(&self) -> Pose2 {
        self.model.pose()
    }

    /// The model pose at a past stamp, if in history.
    pub fn model_pose_at(&self, stamp: Stamp) -> Option<Pose2> {
        self.model.pose_at(stamp)
    }

    /// The operator's goal, if one was set.
    pub fn goal(&self) -> Option<Pose2> {
        self.goal
    }

    /// The plan in force (0: none) and the index of the set point on it.
    pub fn plan(&self) -> (u64, usize) {
        (self.trajectory.plan_id(), self.trajectory.index())
    }

    /// The set point now.
    pub fn set_point(&self) -> (f64, f64) {
        self.trajectory.set_point()
    }

    /// Counters for status.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The last output.
    pub fn output(&self) -> Output {
        self.output
    }
}
