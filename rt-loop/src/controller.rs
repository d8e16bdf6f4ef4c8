//! The cycle's `update`: inputs in, duties out. Plain data, no I/O, no clock (the cycle passes
//! `now`), so the closed-loop tests drive it with simulated time. Real-time safe after
//! [`Controller::new`]: every method is arithmetic on preallocated state.

use shared_types::channels::{Command, CommandKind, EncoderCounts, PoseFix, Safety, TimedPath};
use shared_types::config::rt_loop::{ControlMode, Run, Safety as SafetyLimits};
use shared_types::config::{RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

use crate::control::{approach, turn_towards, PathPd};
use shared_types::channels::safety::flags as safety_flags;
use crate::kinematics::{Drive, WheelSpeeds};
use crate::limits::Limiter;
use crate::manual::Teleop;
use crate::model::Model;
use crate::state::{Event, Machine};
use crate::trajectory::Trajectory;

/// Inputs farther than this from the origin are out of range (m): no room is 10 km across.
const MAX_COORDINATE_M: f64 = 1.0e4;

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
/// A message stamped further than this in the future is out of range (s).
const MAX_FUTURE_S: f64 = 0.5;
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

fn valid_stamp(stamp: Stamp, now: Stamp) -> bool {
    !stamp.is_zero() && stamp.secs_since(now) <= MAX_FUTURE_S
}

fn valid_pose(p: &Pose2) -> bool {
    p.is_finite() && p.x.abs() < MAX_COORDINATE_M && p.y.abs() < MAX_COORDINATE_M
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

    /// An operator command (`robot/command`).
    pub fn command(&mut self, now: Stamp, cmd: &Command) {
        let Some(kind) = CommandKind::from_u32(cmd.kind) else { return self.reject() };
        let needs_pose = matches!(kind, CommandKind::SetGoal | CommandKind::SetInitialPose);
        if needs_pose && !valid_pose(&cmd.pose_in_map) {
            return self.reject();
        }
        match kind {
            CommandKind::Start => {
                if self.machine.handle(Event::Start { has_path: self.trajectory.has_path() }).is_some() {
                    self.trajectory.restart_at_nearest(self.model.pose());
                    self.start_driving(now);
                }
            }
            CommandKind::Stop => {
                self.machine.handle(Event::Stop);
            }
            CommandKind::Reset => {
                self.machine.handle(Event::Reset);
            }
            CommandKind::Teleop => self.teleop_command(now, cmd),
            CommandKind::SetGoal => self.goal = Some(cmd.pose_in_map),
            CommandKind::SetInitialPose => {
                // Moving the model under a driving robot would be a jump; only at rest.
                if self.drives() {
                    self.counters.rejected_inputs += 1;
                } else {
                    self.model.set_pose(cmd.pose_in_map);
                    self.laser = None;
                }
            }
        }
    }

    /// A new plan (`robot/path`); the same plan id again is ignored.
    pub fn path(&mut self, _now: Stamp, path: &TimedPath) {
        if path.check().is_err() {
            return self.reject();
        }
        if path.plan_id == self.trajectory.plan_id() {
            return;
        }
        self.trajectory.load(path, self.actual());
        if self.machine.handle(Event::NewPlan).is_some() {
            self.pd.reset();
        }
    }

    /// A pose fix (`robot/pose_fix`): the dual loop's second input (thesis §8).
    pub fn pose_fix(&mut self, now: Stamp, fix: &PoseFix) {
        let plausible = fix.rms_m.is_finite() && fix.rms_m >= 0.0 && (0.0..=1.0).contains(&fix.inlier_ratio);
        if !(valid_pose(&fix.pose_in_map) && valid_stamp(fix.scan_stamp, now) && plausible) {
            return self.reject();
        }
        if fix.reset {
            // A global relocalisation (issue 13): the pose outright, in any state.
            let pose = self.model.reset_at(fix.scan_stamp, fix.pose_in_map);
            self.last_fix = now;
            self.laser = Some(pose);
            self.last_fix_scan = self.last_fix_scan.max(fix.scan_stamp);
            self.counters.pose_fixes_applied += 1;
            return;
        }
        if fix.degenerate {
            return;
        }
        self.last_fix = now;
        match self.model.apply_fix(fix.scan_stamp, fix.pose_in_map) {
            Ok(_) => {
                self.counters.pose_fixes_applied += 1;
                self.laser = Some(fix.pose_in_map);
                self.last_fix_scan = self.last_fix_scan.max(fix.scan_stamp);
            }
            Err(_) => self.counters.pose_fixes_dropped += 1,
        }
    }

    /// Perception's too-close verdict and heartbeat (`robot/safety`).
    pub fn safety(&mut self, now: Stamp, msg: &Safety) {
        if !valid_stamp(msg.publish_stamp, now) || msg.nearest_m.is_nan() {
            return self.reject();
        }
        self.heartbeat = self.heartbeat.max(msg.publish_stamp);
        self.too_close = msg.too_close;
        // Only a plausible scan stamp can make the verdict fresh: one from the future would
        // otherwise keep every later verdict "fresh" (zero: perception has seen no scan yet).
        if valid_stamp(msg.scan_stamp, now) {
            self.verdict_scan = self.verdict_scan.max(msg.scan_stamp);
        }
        let event = if msg.too_close {
            Event::TooClose
        } else if self.blind(now) {
            // A heartbeat re-sending an old scan's "clear" does not clear anything.
            Event::Blind
        } else if msg.flags & safety_flags::LOST != 0 {
            Event::Lost
        } else if msg.flags & safety_flags::NO_PATH != 0 {
            Event::NoPath
        } else {
            Event::Clear
        };
        let was_blocked = self.machine.state() == RunState::Blocked;
        let was_lost = self.machine.reason() == shared_types::channels::status::reason::LOST;
        if self.machine.handle(event).is_some() && was_blocked && self.machine.state() != RunState::Blocked {
            // Resuming: the pose-fix timeout counts from here, not from before the stop.
            self.start_driving(now);
            if was_lost {
                // Relocalised: follow the plan from the point nearest the new pose.
                self.trajectory.restart_at_nearest(self.model.pose());
            }
        }
    }

    /// Encoder counts (`sim/encoder`): measured wheel speeds for the model (thesis §3).
    pub fn encoder(&mut self, now: Stamp, counts: &EncoderCounts) {
        if !valid_stamp(counts.stamp, now) {
            return self.reject();
        }
        let speeds = match self.encoder {
            Some((last, _)) if counts.stamp > last.stamp => {
                let dt = counts.stamp.secs_since(last.stamp);
                let m = self.drive.metres_per_pulse();
                WheelSpeeds {
                    left: (counts.left_pulses - last.left_pulses) as f64 * m / dt,
                    right: (counts.right_pulses - last.right_pulses) as f64 * m / dt,
                }
            }
            Some((last, speeds)) if counts.stamp == last.stamp => speeds,
            _ => WheelSpeeds::default(),
        };
        self.encoder = Some((*counts, speeds));
    }

    /// The motor backend failed: fault, neutral.
    pub fn motor_failed(&mut self) {
        self.machine.handle(Event::MotorError);
    }

    fn check_timeouts(&mut self, now: Stamp) {
        // In whole nanoseconds, so "older than 300 ms" means exactly that.
        let heartbeat_limit = Stamp::from_secs_f64(self.safety.heartbeat_timeout_s).nanos;
        if self.heartbeat.is_zero() || now.nanos_since(self.heartbeat) > heartbeat_limit {
            self.machine.handle(Event::HeartbeatLost);
        }
        // Perception alive is not the laser seeing: moving needs a verdict about a recent scan
        // (a stalled lidar, or one verdict re-sent as the heartbeat, once let the robot
        // accelerate into a moving obstacle in a soak run).
        if self.drives() && self.blind(now) {
            self.machine.handle(Event::Blind);
        }
        let fix_or_start = self.last_fix.max(self.driving_since);
        if fix_or_start != self.dr_anchor {
            self.dr_anchor = fix_or_start;
            self.since_fix_m = 0.0;
        }
        let stale = now.nanos_since(fix_or_start) > Stamp::from_secs_f64(self.safety.pose_fix_timeout_s).nanos;
        // Stale fixes while following the path: go on by the model, slowed, for a bounded
        // distance (issue 18: open floor beyond the laser's range gives nothing to match).
        // Anywhere else — aligning, the final turn, the last centimetres, which need the laser —
        // and beyond the distance, stop as before (thesis §8: the model alone drifts).
        let following = self.machine.state() == RunState::Following && !self.trajectory.finished();
        self.dead_reckoning = stale && following && self.since_fix_m < self.safety.dead_reckoning_max_m;
        if stale && !self.dead_reckoning {
            self.machine.handle(Event::PoseFixLost);
        }
    }

    /// Whether the newest too-close verdict is about a scan older than `verdict_max_age_s`.
    fn blind(&self, now: Stamp) -> bool {
        self.verdict_scan.is_zero() || now.nanos_since(self.verdict_scan) > Stamp::from_secs_f64(self.safety.verdict_max_age_s).nanos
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
                let (theta_begin, _) = self.trajectory.headings();
                let target = if self.trajectory.index() == 0 { theta_begin } else { self.trajectory.tangent() };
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
            RunState::Manual => self.teleop.request(self.too_close),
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

    /// A teleop command (issue 12): enters Manual from rest, refreshes the deadman in Manual.
    /// Refused (counted) in any other state: a run or a fault is left by Stop or Reset first.
    fn teleop_command(&mut self, now: Stamp, cmd: &Command) {
        if !Teleop::valid(cmd.linear_mps, cmd.angular_radps) || !valid_stamp(cmd.stamp, now) {
            return self.reject();
        }
        let state = self.machine.state();
        if state == RunState::Manual || self.machine.handle(Event::Teleop).is_some() {
            if state != RunState::Manual {
                // Entering Manual: the limiter ramps from rest (thesis §8 a_max, α_max).
                self.limiter.reset();
            }
            self.teleop.set(now, cmd.linear_mps, cmd.angular_radps);
        } else {
            self.counters.rejected_inputs += 1;
        }
    }

    /// The deadman (issue 12): no teleop command for `[manual] deadman_s` ends Manual.
    fn check_deadman(&mut self, now: Stamp) {
        if self.machine.state() == RunState::Manual && self.teleop.expired(now) {
            self.machine.handle(Event::Deadman);
        }
        if self.machine.state() != RunState::Manual {
            self.teleop.clear();
        }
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
