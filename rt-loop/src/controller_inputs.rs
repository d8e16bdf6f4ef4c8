//! The controller's inputs (issue #17 split of `controller.rs`): each message validated
//! (a bad one is counted and, where the state machine says so, stops the robot) and applied;
//! and the checks of what stopped coming (heartbeat, verdict age, pose-fix timeout and dead
//! reckoning, the teleop deadman). Same `Controller`, a second `impl` block.

use shared_types::channels::safety::flags as safety_flags;
use shared_types::channels::{Command, CommandKind, EncoderCounts, PoseFix, Safety, TimedPath};
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, RunState, Stamp};

use super::Controller;
use crate::kinematics::WheelSpeeds;
use crate::manual::Teleop;
use crate::state::Event;

/// Inputs farther than this from the origin are out of range (m): no room is 10 km across.
const MAX_COORDINATE_M: f64 = 1.0e4;
/// A message stamped further than this in the future is out of range (s).
const MAX_FUTURE_S: f64 = 0.5;

fn valid_stamp(stamp: Stamp, now: Stamp) -> bool {
    !stamp.is_zero() && stamp.secs_since(now) <= MAX_FUTURE_S
}

fn valid_pose(p: &Pose2) -> bool {
    p.is_finite() && p.x.abs() < MAX_COORDINATE_M && p.y.abs() < MAX_COORDINATE_M
}

impl Controller {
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
        let pose = self.actual();
        self.trajectory.load(path, pose);
        let behind = wrap_angle(self.trajectory.align_heading() - pose.theta).abs() > core::f64::consts::FRAC_PI_2;
        if self.machine.handle(if behind { Event::PlanBehind } else { Event::NewPlan }).is_some() {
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
        self.turn_blocked = [msg.flags & safety_flags::TURN_LEFT_BLOCKED != 0, msg.flags & safety_flags::TURN_RIGHT_BLOCKED != 0];
        // Only a plausible scan stamp can make the verdict fresh: one from the future would
        // otherwise keep every later verdict "fresh" (zero: perception has seen no scan yet).
        if valid_stamp(msg.scan_stamp, now) {
            self.verdict_scan = self.verdict_scan.max(msg.scan_stamp);
        }
        // Something where the turn in force would sweep stops it, not straight motion, not a
        // turn the other way (issue 17).
        let turn_refused = match self.turn_direction() {
            Some(left) => self.turn_blocked[usize::from(!left)],
            None => false,
        };
        // LOST first: it stands the robot like the others, and it must show while something is
        // also too close, or the operator waits for a clear floor while the robot needs a pose
        // (CI stop 26: kidnapped beside a table, the run stood for TOO_CLOSE, never for LOST).
        let event = if msg.flags & safety_flags::LOST != 0 {
            Event::Lost
        } else if msg.too_close || turn_refused {
            Event::TooClose
        } else if self.blind(now) {
            // A heartbeat re-sending an old scan's "clear" does not clear anything.
            Event::Blind
        } else if msg.flags & safety_flags::NO_PATH != 0 {
            Event::NoPath
        } else {
            Event::Clear
        };
        let was_blocked = self.machine.state() == RunState::Blocked;
        let was_lost = self.machine.lost_in_stop();
        if self.machine.handle(event).is_some() && was_blocked && self.machine.state() != RunState::Blocked {
            // Resuming: the pose-fix timeout counts from here, not from before the stop.
            self.start_driving(now);
            if was_lost {
                // Relocalised: follow the plan from the point nearest the new pose.
                self.trajectory.restart_at_nearest(self.model.pose());
            }
        }
    }

    /// Whether the motion in force, or the one a Blocked run would resume, is a turn whose
    /// corners leave outline + margin, and which way (`Some(true)`: left, ω > 0). Aligning and
    /// FinalTurn turn in place towards their target heading; Following counts when its last
    /// arc was tighter than the corners' reach (|v| < |ω|·reach): on an arc of radius r ≥ reach
    /// the outer front corner of the thesis body (0.45 × 0.43 m, reach 0.31 m) leaves the
    /// outline by at most (l/2)²/(2(r + w/2)) = 0.043 m, inside the 0.05 m margin (thesis §6
    /// step 2). A Blocked Following run stands (v = ω = 0): it resumes, and a tight arc it
    /// then drives is refused by the next verdict.
    fn turn_direction(&self) -> Option<bool> {
        let phase = if self.machine.state() == RunState::Blocked { self.machine.resume() } else { self.machine.state() };
        let theta = self.model.pose().theta;
        let (theta_begin, theta_end) = self.trajectory.headings();
        match phase {
            RunState::Aligning => {
                let target = if self.trajectory.index() == 0 { theta_begin } else { self.trajectory.tangent() };
                Some(wrap_angle(target - theta) > 0.0)
            }
            RunState::FinalTurn => Some(wrap_angle(theta_end - theta) > 0.0),
            RunState::Following if self.output.v.abs() < self.output.omega.abs() * self.turn_reach_m => Some(self.output.omega > 0.0),
            _ => None,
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

    pub(super) fn check_timeouts(&mut self, now: Stamp) {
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
    pub(super) fn blind(&self, now: Stamp) -> bool {
        self.verdict_scan.is_zero() || now.nanos_since(self.verdict_scan) > Stamp::from_secs_f64(self.safety.verdict_max_age_s).nanos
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
    pub(super) fn check_deadman(&mut self, now: Stamp) {
        if self.machine.state() == RunState::Manual && self.teleop.expired(now) {
            self.machine.handle(Event::Deadman);
        }
        if self.machine.state() != RunState::Manual {
            self.teleop.clear();
        }
    }
}
