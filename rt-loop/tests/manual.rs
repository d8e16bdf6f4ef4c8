//! Driving by hand (issue 12) through the whole controller, with simulated time: a teleop
//! command enters Manual from rest and drives within the configured limits, the deadman
//! neutralises, too close refuses forward motion only, and Stop or goal + Start leave Manual.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use rt_loop::{Controller, Output};
use shared_types::channels::status::reason;
use shared_types::channels::{Command, CommandKind, PathPoint, Safety, TimedPath};
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

const DT: f64 = 0.001;

struct Rig {
    c: Controller,
    cfg: RtLoopConfig,
    now: Stamp,
}

impl Rig {
    fn new() -> Rig {
        let cfg: RtLoopConfig = config::load(&repo_configs_dir().join("fast/rt-loop.toml")).unwrap();
        let robot: RobotConfig = config::load(&repo_configs_dir().join("fast/robot.toml")).unwrap();
        let mut r = Rig { c: Controller::new(&cfg, &robot, Pose2::default()), cfg, now: Stamp::from_secs_f64(100.0) };
        r.heartbeat(false);
        r
    }
    fn teleop(&mut self, v: f64, w: f64) {
        let cmd = Command { stamp: self.now, ..Command::teleop(v, w, 1) };
        self.c.command(self.now, &cmd);
    }
    fn command(&mut self, kind: CommandKind) {
        self.c.command(self.now, &Command { stamp: self.now, kind: kind as u32, ..Default::default() });
    }
    fn heartbeat(&mut self, too_close: bool) {
        let now = self.now;
        self.c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: 0.3, too_close, ..Default::default() });
    }
    fn step(&mut self) -> Output {
        self.now = self.now.add_nanos(1_000_000);
        self.c.step(self.now, DT)
    }
    /// `seconds` of cycles with a heartbeat every 50 ms and, when `v`/`w` are given, a teleop
    /// command every 100 ms (the rate of `robot teleop`).
    fn drive(&mut self, seconds: f64, teleop: Option<(f64, f64)>, too_close: bool) -> Output {
        let mut out = Output::default();
        for k in 0..(seconds / DT).round() as u64 {
            if k % 50 == 0 {
                self.heartbeat(too_close);
            }
            if let (0, Some((v, w))) = (k % 100, teleop) {
                self.teleop(v, w);
            }
            out = self.step();
        }
        out
    }
}

fn is_neutral(out: Output) -> bool {
    out.duty_left == 0.5 && out.duty_right == 0.5
}

#[test]
fn teleop_enters_manual_and_drives_within_the_limits() {
    let mut r = Rig::new();
    r.teleop(5.0, 0.0);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Manual, reason::NONE));
    // The first cycle: one acceleration step from rest, not the 5 m/s asked for.
    let out = r.step();
    let a_step = r.cfg.limits.a_max_mps2 / r.cfg.cycle.rate_hz;
    assert!((out.v - a_step).abs() < 1e-12, "{out:?}");
    assert!(out.duty_left < 0.5 && out.duty_right < 0.5, "forward: both duties below neutral, {out:?}");
    let out = r.drive(4.0, Some((5.0, 0.0)), false);
    assert_eq!(out.v, r.cfg.limits.v_max_mps, "clamped to v_max");
    assert!(r.c.model_pose().x > 0.5, "the model drove: {:?}", r.c.model_pose());
    let out = r.drive(4.0, Some((0.0, -9.0)), false);
    assert_eq!(out.omega, -r.cfg.limits.omega_max_radps, "clamped to ω_max");
    assert_eq!(r.c.state(), RunState::Manual);
}

#[test]
fn deadman_neutralises_after_the_configured_silence() {
    let mut r = Rig::new();
    r.drive(1.0, Some((0.1, 0.2)), false);
    assert!(!is_neutral(r.c.output()));
    // Commands every 100 ms ended with the last loop; the last one came 99 cycles ago… plus
    // the rest of the silence: the deadman (0.3 s) fires exactly once the limit has passed.
    r.teleop(0.1, 0.2);
    for _ in 0..300 {
        r.heartbeat(false);
        assert!(!is_neutral(r.step()), "still within the deadman");
        assert_eq!(r.c.state(), RunState::Manual);
    }
    let out = r.step();
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Waiting, reason::DEADMAN));
    assert!(is_neutral(out) && out.v == 0.0 && out.omega == 0.0, "{out:?}");
    // A new command re-enters Manual and ramps from rest again.
    r.teleop(0.1, 0.0);
    assert_eq!(r.c.state(), RunState::Manual);
    let out = r.step();
    assert!(out.v <= r.cfg.limits.a_max_mps2 / r.cfg.cycle.rate_hz + 1e-12, "{out:?}");
}

#[test]
fn too_close_refuses_forward_but_allows_backing_and_turning() {
    let mut r = Rig::new();
    r.drive(2.0, Some((0.2, 0.0)), false);
    assert!(r.c.output().v > 0.1);
    // Something in the stop zone: forward motion decelerates to zero (the limiter's ramp) and
    // stays there while the operator keeps pushing forward.
    let out = r.drive(3.0, Some((0.2, 0.0)), true);
    assert_eq!(out.v, 0.0, "{out:?}");
    assert!(is_neutral(out), "standing: {out:?}");
    assert_eq!(r.c.state(), RunState::Manual, "too close does not leave Manual");
    let x = r.c.model_pose().x;
    r.drive(2.0, Some((0.2, 0.0)), true);
    assert!((r.c.model_pose().x - x).abs() < 1e-12, "no forward motion while too close");
    let out = r.drive(2.0, Some((-0.1, 0.0)), true);
    assert!(out.v < 0.0, "backing away is allowed: {out:?}");
    let out = r.drive(2.0, Some((0.0, 0.5)), true);
    assert!(out.omega > 0.0, "turning is allowed: {out:?}");
}

#[test]
fn stop_or_goal_and_start_leave_manual_and_bad_teleop_faults() {
    let mut r = Rig::new();
    r.drive(1.0, Some((0.1, 0.0)), false);
    r.command(CommandKind::Stop);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Waiting, reason::OPERATOR_STOP));
    assert!(is_neutral(r.step()));

    // Goal + start: with a plan loaded, Start leaves Manual for Aligning.
    r.drive(0.5, Some((0.1, 0.0)), false);
    let mut p = Box::new(TimedPath::EMPTY);
    p.plan_id = 3;
    p.len = 101;
    for i in 0..101 {
        p.points[i] = PathPoint { x: 1.0 + 0.01 * i as f64, y: 0.0, t: 0.1 * i as f64 };
    }
    p.goal = Pose2::new(2.0, 0.0, 0.0);
    r.c.path(r.now, &p);
    assert_eq!(r.c.state(), RunState::Manual, "a plan alone does not leave Manual");
    r.command(CommandKind::Start);
    assert_eq!(r.c.state(), RunState::Aligning);
    // A teleop command during a run is refused and counted, the run goes on.
    let rejected = r.c.counters().rejected_inputs;
    r.teleop(0.1, 0.0);
    assert_eq!((r.c.state(), r.c.counters().rejected_inputs), (RunState::Aligning, rejected + 1));

    // A non-finite teleop command in Manual: the sender is broken, fault to neutral.
    let mut r = Rig::new();
    r.drive(0.5, Some((0.1, 0.0)), false);
    r.teleop(f64::NAN, 0.0);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::INVALID_INPUT));
    assert!(is_neutral(r.step()));
    // … and at rest it is only counted.
    let mut r = Rig::new();
    r.teleop(0.0, f64::INFINITY);
    assert_eq!((r.c.state(), r.c.counters().rejected_inputs), (RunState::Waiting, 1));
}

#[test]
fn manual_faults_when_perception_goes_silent() {
    let mut r = Rig::new();
    r.drive(0.5, Some((0.1, 0.0)), false);
    for k in 0..400 {
        if k % 100 == 0 {
            r.teleop(0.1, 0.0);
        }
        r.step();
    }
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::HEARTBEAT_LOST));
    assert!(is_neutral(r.c.output()));
}
