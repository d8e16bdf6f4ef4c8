//! The controller's safety behaviour and commands, with simulated time (thesis §8–§9):
//! stale heartbeat → neutral within one cycle, lost pose fixes → fault, invalid inputs rejected
//! and counted, too close → blocked and resumed, and the operator commands.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use rt_loop::{Controller, Output};
use shared_types::channels::status::reason;
use shared_types::channels::{Command, CommandKind, EncoderCounts, PathPoint, PoseFix, Safety, TimedPath};
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};
use shared_types::geometry::wrap_angle;

const DT: f64 = 0.001;

struct Rig {
    c: Controller,
    now: Stamp,
}

fn configs() -> (RtLoopConfig, RobotConfig) {
    (
        config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap(),
        config::load(&repo_configs_dir().join("robot.toml")).unwrap(),
    )
}

fn path(plan_id: u64, y: f64) -> Box<TimedPath> {
    let mut p = Box::new(TimedPath::EMPTY);
    p.plan_id = plan_id;
    p.len = 201;
    for i in 0..201 {
        p.points[i] = PathPoint { x: 0.01 * i as f64, y, t: 0.5 * i as f64 };
    }
    p.goal = Pose2::new(2.0, y, 0.0);
    p
}

impl Rig {
    fn new() -> Rig {
        let (cfg, robot) = configs();
        Rig { c: Controller::new(&cfg, &robot, Pose2::default()), now: Stamp::from_secs_f64(100.0) }
    }
    fn command(&mut self, kind: CommandKind, pose: Pose2) {
        self.c.command(self.now, &Command { stamp: self.now, pose_in_map: pose, seq: 1, kind: kind as u32, ..Default::default() });
    }
    fn heartbeat(&mut self, too_close: bool) {
        let now = self.now;
        self.c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: 0.5, too_close, ..Default::default() });
    }
    fn fix(&mut self, pose: Pose2) {
        let now = self.now;
        self.c.pose_fix(now, &PoseFix { scan_stamp: now.add_secs_f64(-0.1), publish_stamp: now, pose_in_map: pose, rms_m: 0.01, inlier_ratio: 0.9, seq: 1, ..Default::default() });
    }
    fn step(&mut self) -> Output {
        self.now = self.now.add_nanos(1_000_000);
        self.c.step(self.now, DT)
    }
    /// Cycles for `seconds` with heartbeats every 100 ms and fixes (at the model pose) every 500 ms.
    fn drive(&mut self, seconds: f64) -> Output {
        let mut out = Output::default();
        for k in 0..(seconds / DT) as u64 {
            if k % 100 == 0 {
                self.heartbeat(false);
            }
            if k % 500 == 0 {
                let pose = self.c.model_pose_at(self.now.add_secs_f64(-0.1)).unwrap_or(self.c.model_pose());
                self.fix(pose);
            }
            out = self.step();
        }
        out
    }
    /// Waiting → Aligning → Following on a path along +x, heading already along it.
    fn following() -> Rig {
        let mut r = Rig::new();
        r.c.path(r.now, &path(1, 0.0));
        r.heartbeat(false);
        r.command(CommandKind::Start, Pose2::default());
        assert_eq!(r.c.state(), RunState::Aligning);
        r.drive(0.01);
        assert_eq!(r.c.state(), RunState::Following);
        r.drive(5.0);
        assert!(r.c.output().v > 0.0);
        r
    }
}

fn is_neutral(out: Output) -> bool {
    out.duty_left == 0.5 && out.duty_right == 0.5
}

#[test]
fn stale_heartbeat_faults_to_neutral_within_one_cycle() {
    let mut r = Rig::following();
    assert!(!is_neutral(r.c.output()));
    // The last heartbeat now; 300 ms later it is still fresh, one cycle after that it is not.
    r.heartbeat(false);
    for _ in 0..300 {
        r.step();
        assert_eq!(r.c.state(), RunState::Following);
    }
    let out = r.step();
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::HEARTBEAT_LOST));
    assert!(is_neutral(out), "{out:?}");
    // Reset leaves the fault; start is refused into a fault again while perception is gone.
    r.command(CommandKind::Reset, Pose2::default());
    assert_eq!(r.c.state(), RunState::Waiting);
    r.command(CommandKind::Start, Pose2::default());
    assert!(is_neutral(r.step()));
    assert_eq!(r.c.state(), RunState::Fault);
}

#[test]
fn no_pose_fix_while_driving_stops() {
    let mut r = Rig::following();
    // Dead reckoning (issue 18, tests/dead_reckoning.rs) bounds the distance, not the time.
    for k in 0..300_000 {
        if k % 100 == 0 {
            r.heartbeat(false);
        }
        r.step();
        if r.c.state() == RunState::Fault {
            break;
        }
    }
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::POSE_FIX_LOST));
    assert!(is_neutral(r.c.output()));
}

#[test]
fn invalid_inputs_are_rejected_and_counted() {
    let mut r = Rig::new();
    r.heartbeat(false);
    r.fix(Pose2::new(f64::NAN, 0.0, 0.0));
    let mut bad_path = path(7, 0.0);
    bad_path.points[3].t = -1.0;
    r.c.path(r.now, &bad_path);
    r.c.command(r.now, &Command { kind: 99, ..Default::default() });
    r.command(CommandKind::SetGoal, Pose2::new(f64::INFINITY, 0.0, 0.0));
    let now = r.now;
    r.c.safety(now, &Safety { publish_stamp: now.add_secs_f64(5.0), ..Default::default() });
    assert_eq!(r.c.counters().rejected_inputs, 5);
    assert_eq!(r.c.plan().0, 0, "the bad path was not taken");
    assert_eq!(r.c.state(), RunState::Waiting, "at rest a bad input does not fault");
    // While driving it does: the producer is broken.
    let mut r = Rig::following();
    r.fix(Pose2::new(0.0, 1e9, 0.0));
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::INVALID_INPUT));
    assert!(is_neutral(r.step()));
}

#[test]
fn too_close_blocks_with_neutral_and_resumes_when_clear() {
    let mut r = Rig::following();
    let set_point = r.c.set_point();
    r.heartbeat(true);
    assert_eq!((r.c.state(), r.c.reason(), r.c.stops()), (RunState::Blocked, reason::TOO_CLOSE, 1));
    for _ in 0..250 {
        assert!(is_neutral(r.step()));
    }
    assert_eq!(r.c.set_point(), set_point, "the set point holds while blocked");
    r.heartbeat(false);
    assert_eq!(r.c.state(), RunState::Following);
    let out = r.drive(1.0);
    assert!(!is_neutral(out));
}

/// CI stop 26: kidnapped beside a table, the robot's verdicts said too close and LOST at once,
/// and rt-loop stood for TOO_CLOSE only, so the operator never saw LOST. LOST shows first; once
/// relocalised the stop names what still holds it, and it resumes by aligning.
#[test]
fn lost_shows_while_also_too_close_and_the_stop_resumes_by_aligning() {
    use shared_types::channels::safety::flags;
    let verdict = |r: &mut Rig, too_close: bool, f: u32| {
        let now = r.now;
        r.c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: 0.1, too_close, flags: f, ..Default::default() });
    };
    let mut r = Rig::following();
    verdict(&mut r, true, 0);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::TOO_CLOSE));
    verdict(&mut r, true, flags::LOST);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::LOST), "LOST hidden behind too close");
    for _ in 0..100 {
        assert!(is_neutral(r.step()));
    }
    verdict(&mut r, true, 0);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::TOO_CLOSE), "relocalised: now it stands for the obstacle");
    assert!(is_neutral(r.step()));
    verdict(&mut r, false, 0);
    assert_eq!(r.c.state(), RunState::Aligning, "a stop that was lost resumes by aligning");
    // Lost while driving with something too close: LOST too.
    let mut r = Rig::following();
    verdict(&mut r, true, flags::LOST);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::LOST));
    assert!(is_neutral(r.step()));
}

/// Issue 17: `TURN_LEFT_BLOCKED` / `TURN_RIGHT_BLOCKED` stop a turn that way (Aligning turns in
/// place), not a turn the other way, not straight motion.
#[test]
fn a_blocked_turn_direction_stops_that_turn_only() {
    use shared_types::channels::safety::flags;
    let verdict = |r: &mut Rig, f: u32| {
        let now = r.now;
        r.c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: 0.5, flags: f, ..Default::default() });
    };
    // Facing +90°, the path along +x: Aligning turns right (ω < 0).
    let mut r = Rig::new();
    r.c.path(r.now, &path(1, 0.0));
    r.heartbeat(false);
    r.command(CommandKind::SetInitialPose, Pose2::new(0.0, 0.0, 1.0));
    r.command(CommandKind::Start, Pose2::default());
    r.drive(0.2);
    assert!(r.c.output().omega < 0.0);
    verdict(&mut r, flags::TURN_LEFT_BLOCKED);
    assert_eq!(r.c.state(), RunState::Aligning, "a left-turn zone does not stop a right turn");
    verdict(&mut r, flags::TURN_RIGHT_BLOCKED);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::TOO_CLOSE));
    assert!(is_neutral(r.step()));
    verdict(&mut r, flags::TURN_RIGHT_BLOCKED);
    assert_eq!(r.c.state(), RunState::Blocked, "stays while the turn it would resume is blocked");
    verdict(&mut r, 0);
    assert_eq!(r.c.state(), RunState::Aligning);
    // Following a straight path: both turn zones blocked change nothing.
    let mut r = Rig::following();
    verdict(&mut r, flags::TURN_LEFT_BLOCKED | flags::TURN_RIGHT_BLOCKED);
    assert_eq!(r.c.state(), RunState::Following);
    assert!(r.step().v > 0.0);
}

#[test]
fn a_new_plan_behind_the_robot_is_aligned_to_not_driven_backwards() {
    // Following along +x; the new plan runs back along −x through the robot (a replan after a
    // box left the laser's view, soak seed 1 run 12): following it at once drove backwards.
    let mut r = Rig::following();
    let mut back = path(2, 0.0);
    for i in 0..201 {
        back.points[i].x = 2.0 - 0.01 * i as f64;
    }
    back.goal = Pose2::new(0.0, 0.0, std::f64::consts::PI);
    back.theta_begin = std::f64::consts::PI;
    r.c.path(r.now, &back);
    assert_eq!(r.c.state(), RunState::Aligning, "a plan 180° behind is aligned to first");
    let mut min_v = f64::INFINITY;
    // configs/rt-loop.toml aligns at the thesis's 0.04 rad/s: π takes ~80 s.
    for _ in 0..1200 {
        min_v = min_v.min(r.drive(0.1).v);
        if r.c.state() == RunState::Following {
            break;
        }
    }
    assert!(min_v >= 0.0, "drove backwards at {min_v} m/s");
    assert_eq!(r.c.state(), RunState::Following, "aligned, it follows the new plan");
    assert!(wrap_angle(r.c.model_pose().theta - std::f64::consts::PI).abs() < 0.1, "heading {}", r.c.model_pose().theta);
    // A plan that continues ahead (1 cm aside) is followed at once, as before.
    let mut r = Rig::following();
    r.c.path(r.now, &path(3, 0.01));
    assert_eq!(r.c.state(), RunState::Following);
}

#[test]
fn stop_goal_initial_pose_and_plan_switch() {
    let mut r = Rig::following();
    r.command(CommandKind::SetGoal, Pose2::new(2.0, 0.0, 1.0));
    assert_eq!(r.c.goal(), Some(Pose2::new(2.0, 0.0, 1.0)));
    // A new plan 1 cm to the side: continue from its nearest point, no jump in the set point.
    let (x_before, _) = r.c.set_point();
    r.c.path(r.now, &path(2, 0.01));
    let (x_after, y_after) = r.c.set_point();
    assert_eq!((r.c.plan().0, r.c.state()), (2, RunState::Following));
    assert!((x_after - r.c.model_pose().x).abs() <= 0.006 && (x_after - x_before).abs() < 0.02 && y_after == 0.01);
    // Initial pose is refused while driving, taken at rest.
    r.command(CommandKind::SetInitialPose, Pose2::new(5.0, 5.0, 0.0));
    assert!(r.c.model_pose().x < 1.0);
    r.command(CommandKind::Stop, Pose2::default());
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Waiting, reason::OPERATOR_STOP));
    assert!(is_neutral(r.step()));
    r.command(CommandKind::SetInitialPose, Pose2::new(5.0, 5.0, 0.3));
    assert_eq!(r.c.model_pose(), Pose2::new(5.0, 5.0, 0.3));
}

#[test]
fn whole_run_aligns_follows_turns_and_finishes() {
    let mut r = Rig::new();
    let mut p = path(1, 0.0);
    p.theta_end = 0.3;
    r.c.path(r.now, &p);
    r.heartbeat(false);
    // Start facing 90° off θ_begin = 0: align at 0.04 rad/s until within 5° (thesis §8).
    r.command(CommandKind::SetInitialPose, Pose2::new(0.0, 0.0, 1.0));
    r.command(CommandKind::Start, Pose2::default());
    let out = r.drive(0.5);
    assert_eq!(r.c.state(), RunState::Aligning);
    assert!(out.omega < 0.0 && out.v == 0.0, "{out:?}");
    let mut seen = vec![r.c.state()];
    for _ in 0..300 {
        r.drive(1.0);
        if seen.last() != Some(&r.c.state()) {
            seen.push(r.c.state());
        }
        if r.c.state() == RunState::Done {
            break;
        }
    }
    assert_eq!(seen, [RunState::Aligning, RunState::Following, RunState::FinalTurn, RunState::Done]);
    assert!((r.c.model_pose().theta - 0.3).abs() < 0.0175, "θ_end within 1°: {:?}", r.c.model_pose());
    assert!(r.c.model_pose().distance_to(&Pose2::new(2.0, 0.0, 0.0)) <= 0.02);
    assert!(is_neutral(r.step()));
}

#[test]
fn encoders_drive_the_model_when_enabled() {
    let (mut cfg, robot) = configs();
    cfg.control.use_encoders = true;
    let mut c = Controller::new(&cfg, &robot, Pose2::default());
    let mut now = Stamp::from_secs_f64(10.0);
    // 3570 pulses per wheel turn of 2π·0.085 m: one pulse per ms on both wheels = 14.96 cm/s.
    for k in 0..1000i64 {
        now = now.add_nanos(1_000_000);
        c.encoder(now, &EncoderCounts { stamp: now, left_pulses: k, right_pulses: k });
        c.step(now, DT);
    }
    let expected = 999.0 * 2.0 * std::f64::consts::PI * 0.085 / 3570.0;
    assert!((c.model_pose().x - expected).abs() < 1e-3, "{:?} vs {expected}", c.model_pose());
}
