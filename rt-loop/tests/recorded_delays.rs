//! The closed loop of `closed_loop.rs` (controller + a plant that moves 62–90 % of what it is
//! told through a 0.3 s lag, thesis Table 6-1) fed with pose fixes on two dead-time patterns:
//! the perception delays of a real run (each recorded pose fix's publish − scan stamp, at the
//! recorded scan times, tests/data/thesis-fast-pose-fixes.mcap), and the thesis's 0.3–1.1 s dead
//! time with one scan in flight. The dual loop stays within 2 cm of the path on both; the simple
//! loop (the laser pose straight into the PD) does not. Time is simulated; no clock is read.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::path::Path;

use rt_loop::kinematics::Drive;
use rt_loop::Controller;
use shared_types::channels::{Command, CommandKind, PoseFix, Safety, TimedPath};
use shared_types::config::rt_loop::ControlMode;
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

mod bench;

use bench::{lab_path, Noise, Plant, DT};
const TRACE: &str = "thesis-fast-pose-fixes.mcap";

/// Distance from (x, y) to the path polyline.
fn distance_to_path(path: &TimedPath, x: f64, y: f64) -> f64 {
    let mut best = f64::INFINITY;
    for w in path.valid_points().windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = dx * dx + dy * dy;
        let f = if len2 > 0.0 { (((x - a.x) * dx + (y - a.y) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        best = best.min((x - a.x - f * dx).hypot(y - a.y - f * dy));
    }
    best
}

/// Each fix as (scan time, publish time) in ns after the first recorded scan.
fn recorded_fix_times() -> Vec<(u64, u64)> {
    #[derive(serde::Deserialize)]
    struct Fix {
        scan_stamp: u64,
        publish_stamp: u64,
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data").join(TRACE);
    let bytes = std::fs::read(&path).unwrap();
    let mut fixes: Vec<Fix> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "robot/pose_fix")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    fixes.sort_by_key(|f| f.scan_stamp);
    let first = fixes[0].scan_stamp;
    fixes.iter().map(|f| (f.scan_stamp - first, f.publish_stamp - first)).collect()
}

/// When fixes are taken and land.
enum DeadTime {
    /// The recorded (scan, publish) times, repeated end to end for as long as the run lasts.
    Recorded(Vec<(u64, u64)>),
    /// One scan in flight: taken when the previous fix lands, landing 0.3–1.1 s later.
    Thesis,
}

#[derive(Debug)]
struct Run {
    final_state: RunState,
    max_deviation_m: f64,
    fixes: usize,
    max_delay_s: f64,
    seconds: f64,
}

fn run(mode: ControlMode, dead_time: &DeadTime, seed: u64) -> Run {
    let mut cfg: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    cfg.control.mode = mode;
    let robot: RobotConfig = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let path = lab_path(0.02);
    let mut c = Controller::new(&cfg, &robot, Pose2::default());
    let mut plant = Plant { pose: Pose2::new(0.5, 1.0, 0.3), left: 0.0, right: 0.0, drive: Drive::from_config(&robot) };
    let mut noise = Noise(seed);
    let t0 = Stamp::from_secs_f64(1000.0);
    let mut now = t0;
    // The operator's approximate start pose (thesis §8): 1 cm and 1° off.
    c.command(now, &Command { stamp: now, pose_in_map: Pose2::new(0.51, 0.99, 0.317), seq: 1, kind: CommandKind::SetInitialPose as u32, ..Default::default() });
    c.path(now, &path);
    let heartbeat = |now: Stamp| Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, seq: 0, ..Default::default() };
    c.safety(now, &heartbeat(now));
    c.command(now, &Command { stamp: now, seq: 2, kind: CommandKind::Start as u32, ..Default::default() });
    // The plant's pose at every step: a fix reports where the robot was when its scan was taken.
    let mut history: Vec<Pose2> = vec![plant.pose];
    let period = match dead_time {
        DeadTime::Recorded(times) => times.last().map_or(0, |&(_, p)| p) + 100_000_000,
        DeadTime::Thesis => 0,
    };
    let (mut next, mut thesis_scan, mut thesis_due) = (0usize, 0u64, (0.3 + 0.8 * noise.uniform()) * 1e9);
    let (mut max_dev, mut fixes, mut max_delay) = (0.0f64, 0usize, 0.0f64);
    let steps = (600.0 / DT) as u64;
    let mut k = 0u64;
    while k < steps && c.state() != RunState::Done && c.state() != RunState::Fault {
        k += 1;
        now = now.add_nanos(1_000_000);
        let elapsed = k * 1_000_000;
        if k.is_multiple_of(100) {
            c.safety(now, &heartbeat(now));
        }
        // Every fix due by now: (scan, publish) in ns after t0.
        loop {
            let (scan, publish) = match dead_time {
                DeadTime::Recorded(times) => {
                    let (s, p) = times[next % times.len()];
                    let lap = (next / times.len()) as u64 * period;
                    (s + lap, p + lap)
                }
                DeadTime::Thesis => (thesis_scan, thesis_due as u64),
            };
            if publish > elapsed {
                break;
            }
            let at = history[((scan / 1_000_000) as usize).min(history.len() - 1)];
            let pose_in_map = Pose2::new(at.x + noise.symmetric(0.005), at.y + noise.symmetric(0.005), at.theta + noise.symmetric(0.005));
            let fix = PoseFix { scan_stamp: t0.add_nanos(scan), publish_stamp: now, pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, seq: fixes as u64 + 1, ..Default::default() };
            c.pose_fix(now, &fix);
            fixes += 1;
            max_delay = max_delay.max((elapsed - scan) as f64 * 1e-9);
            match dead_time {
                DeadTime::Recorded(_) => next += 1,
                DeadTime::Thesis => {
                    thesis_scan = elapsed;
                    thesis_due = elapsed as f64 + (0.3 + 0.8 * noise.uniform()) * 1e9;
                }
            }
        }
        let out = c.step(now, DT);
        plant.step(out.duty_left, out.duty_right);
        history.push(plant.pose);
        if c.state() == RunState::Following && k.is_multiple_of(100) {
            max_dev = max_dev.max(distance_to_path(&path, plant.pose.x, plant.pose.y));
        }
    }
    Run { final_state: c.state(), max_deviation_m: max_dev, fixes, max_delay_s: max_delay, seconds: k as f64 * DT }
}

fn dual_within_2_cm_simple_not(dead_time: &DeadTime, seed: u64) {
    let dual = run(ControlMode::Dual, dead_time, seed);
    let simple = run(ControlMode::Simple, dead_time, seed);
    println!("seed {seed}\n dual:   {dual:?}\n simple: {simple:?}");
    assert!(dual.fixes > 100, "{dual:?}");
    assert_eq!(dual.final_state, RunState::Done, "{dual:?}");
    assert!(dual.seconds < 600.0, "{dual:?}");
    assert!(dual.max_deviation_m < 0.02, "dual loop left the path: {dual:?}");
    assert!(simple.max_deviation_m >= 0.02, "simple loop stayed within 2 cm: {simple:?}");
}

#[test]
fn recorded_perception_delays_dual_loop_within_2_cm_simple_loop_not() {
    let times = recorded_fix_times();
    // The committed trace is a whole run's fixes, each published after its scan.
    assert!(times.len() > 500 && times.iter().all(|&(s, p)| p > s), "{} fixes", times.len());
    let dead_time = DeadTime::Recorded(times);
    for seed in [0x9e37_79b9_7f4a_7c15, 7] {
        dual_within_2_cm_simple_not(&dead_time, seed);
    }
}

#[test]
fn thesis_dead_time_dual_loop_within_2_cm_simple_loop_not() {
    for seed in [0x9e37_79b9_7f4a_7c15, 7] {
        dual_within_2_cm_simple_not(&DeadTime::Thesis, seed);
        let run = run(ControlMode::Dual, &DeadTime::Thesis, seed);
        assert!(run.max_delay_s > 0.9 && run.max_delay_s <= 1.1 + 1e-3, "{run:?}");
    }
}
