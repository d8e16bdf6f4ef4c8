//! Measured time (issue #17): a 50 ms stall of the cycle mid-path — the process was not
//! scheduled, the motors kept the held duties and the robot drove on — leaves the model pose
//! within 1 mm of a run without the stall, because the cycle after it advances the model, the
//! trajectory and the controllers by the 50 ms that really passed. (With a fixed 1 ms step the
//! model fell 49 ms of travel behind: 11 mm at the fast configuration's 0.225 m/s.) The closed-
//! loop bench of `closed_loop.rs`; time is simulated, no clock is read.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use rt_loop::kinematics::Drive;
use rt_loop::Controller;
use shared_types::channels::{Command, CommandKind, PoseFix, Safety};
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

mod bench;

use bench::{lab_path, Noise, Plant, DT};

/// The stall starts after this many cycles of Following (2 s: at speed on the first leg).
const STALL_AFTER_FOLLOWING: u64 = 2000;
/// Stall length, cycles of 1 ms.
const STALL_MS: u64 = 50;
/// How long after the stall the two runs are compared (cycles).
const COMPARE_MS: u64 = 3000;

/// One sample per cycle from the stall's start on: (cycle number, model pose, true pose).
type Samples = Vec<(u64, Pose2, Pose2)>;

/// `dead` = (shortest, spread) of the scan → fix delay, s: the thesis's 0.3–1.1 s at its speed,
/// 0.1–0.3 s at the fast configuration's (whose pose-fix timeout is 1 s).
fn run(configs: &str, speed: f64, dead: (f64, f64), stall: bool) -> (Samples, f64) {
    let dir = repo_configs_dir().join(configs);
    let cfg: RtLoopConfig = config::load(&dir.join("rt-loop.toml")).unwrap();
    let robot: RobotConfig = config::load(&dir.join("robot.toml")).unwrap();
    let path = lab_path(speed);
    let start = Pose2::new(0.5, 1.0, 0.3);
    let mut c = Controller::new(&cfg, &robot, Pose2::default());
    let mut plant = Plant { pose: start, left: 0.0, right: 0.0, drive: Drive::from_config(&robot) };
    let mut noise = Noise(7);
    let mut now = Stamp::from_secs_f64(1000.0);
    c.command(now, &Command { stamp: now, pose_in_map: Pose2::new(0.51, 0.99, 0.3 + 0.017), seq: 1, kind: CommandKind::SetInitialPose as u32, ..Default::default() });
    c.path(now, &path);
    let heartbeat = |now: Stamp| Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, seq: 0, ..Default::default() };
    c.safety(now, &heartbeat(now));
    c.command(now, &Command { stamp: now, seq: 2, kind: CommandKind::Start as u32, ..Default::default() });
    let (mut scan_stamp, mut scan_pose) = (now, plant.pose);
    let mut fix_due = now.add_secs_f64(dead.0 + dead.1 * noise.uniform());
    let (mut following, mut stall_at, mut speed_at_stall) = (0u64, None, 0.0);
    let mut last_step = now;
    let mut samples = Samples::new();
    let mut k = 0u64;
    while stall_at.is_none_or(|s| k < s + COMPARE_MS) {
        k += 1;
        now = now.add_nanos(1_000_000);
        let stalled = stall && stall_at.is_some_and(|s| k > s && k <= s + STALL_MS);
        // Inputs arrive on time; in a stall they wait in the relay's rings, as in rt-loop.
        if !stalled {
            if k.is_multiple_of(100) {
                c.safety(now, &heartbeat(now));
            }
            if now >= fix_due {
                let pose_in_map = Pose2::new(scan_pose.x + noise.symmetric(0.005), scan_pose.y + noise.symmetric(0.005), scan_pose.theta + noise.symmetric(0.005));
                c.pose_fix(now, &PoseFix { scan_stamp, publish_stamp: now, pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, seq: k, ..Default::default() });
                (scan_stamp, scan_pose) = (now, plant.pose);
                fix_due = now.add_secs_f64(dead.0 + dead.1 * noise.uniform());
            }
            // The cycle's step is the time since the previous cycle, as `RtLoop::cycle` passes it.
            c.step(now, now.secs_since(last_step));
            last_step = now;
        }
        // The plant runs on with the duties last written (held through a stall).
        let out = c.output();
        plant.step(out.duty_left, out.duty_right);
        if c.state() == RunState::Following {
            following += 1;
        }
        if stall_at.is_none() && following == STALL_AFTER_FOLLOWING {
            stall_at = Some(k);
            speed_at_stall = out.v;
        }
        if stall_at.is_some() && !stalled {
            samples.push((k, c.model_pose(), plant.pose));
        }
        assert_ne!(c.state(), RunState::Fault, "cycle {k}, reason {}, stall {stall}, configs {configs}", c.reason());
    }
    (samples, speed_at_stall)
}

/// Largest distance between the model poses (and true poses) of the two runs at the same cycle.
fn largest_differences(a: &Samples, b: &Samples) -> (f64, f64) {
    let (mut model, mut truth) = (0.0f64, 0.0f64);
    for (k, model_b, truth_b) in b {
        let (_, model_a, truth_a) = a.iter().find(|s| s.0 == *k).unwrap();
        model = model.max(model_a.distance_to(model_b));
        truth = truth.max(truth_a.distance_to(truth_b));
    }
    (model, truth)
}

#[test]
fn a_50_ms_stall_mid_path_leaves_the_model_within_1_mm() {
    for (configs, speed, dead) in [("fast", 0.2, (0.1, 0.2)), ("", 0.02, (0.3, 0.8))] {
        let (smooth, v) = run(configs, speed, dead, false);
        let (stalled, v_stalled) = run(configs, speed, dead, true);
        assert_eq!(v, v_stalled, "the runs are the same up to the stall");
        assert_eq!(stalled.len() as u64, COMPARE_MS - STALL_MS + 1);
        let (model, truth) = largest_differences(&smooth, &stalled);
        // What a fixed 1 ms step would have lost: the stall's travel less one cycle.
        let fixed_step_error = v * (STALL_MS - 1) as f64 * DT;
        println!("configs/{configs}: v {v:.4} m/s at the stall; model pose differs by up to {:.3} mm, true pose by {:.3} mm over {COMPARE_MS} ms (a fixed step would lose {:.2} mm)", model * 1e3, truth * 1e3, fixed_step_error * 1e3);
        assert!(v > 0.5 * speed, "at speed when the stall comes: {v}");
        assert!(model < 0.001, "model pose {model} m off after a {STALL_MS} ms stall");
        assert!(truth < 0.001, "true pose {truth} m off after a {STALL_MS} ms stall");
    }
}
