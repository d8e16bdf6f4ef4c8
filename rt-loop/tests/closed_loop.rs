//! Closed loop in one process (thesis §8): the controller drives a plant that moves only
//! 62–90 % of what it is told (thesis Table 6-1) through a first-order lag, and receives pose
//! fixes 0.3–1.1 s after their scan (the thesis's dead time). The dual loop follows a lab path
//! within 2 cm without oscillating; the simple loop (laser pose straight into the PD) does not.
//! Time is simulated: the controller takes `now` as data, so no test depends on the clock.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use rt_loop::kinematics::Drive;
use rt_loop::Controller;
use shared_types::channels::{Command, CommandKind, PoseFix, Safety, TimedPath};
use shared_types::config::rt_loop::ControlMode;
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

mod bench;

use bench::{lab_path, Noise, Plant, DT};

/// Signed distance from (x, y) to the path polyline, positive left of the path.
fn offset_from_path(path: &TimedPath, x: f64, y: f64) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for w in path.valid_points().windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = dx * dx + dy * dy;
        let f = if len2 > 0.0 { (((x - a.x) * dx + (y - a.y) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let d = (x - a.x - f * dx).hypot(y - a.y - f * dy);
        if d < best.0 {
            best = (d, (dx * (y - a.y) - dy * (x - a.x)).signum() * d);
        }
    }
    best.1
}

#[derive(Debug)]
struct Run {
    final_state: RunState,
    max_deviation_m: f64,
    rms_deviation_m: f64,
    omega_sign_changes: usize,
    /// Swings of the offset from the path from beyond −3 mm to beyond +3 mm or back.
    offset_swings: usize,
    goal_error_m: f64,
    /// Simulated seconds until Done (or the limit).
    seconds: f64,
}

fn run(mode: ControlMode, seconds: f64, seed: u64) -> Run {
    let mut cfg: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    cfg.control.mode = mode;
    let robot: RobotConfig = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let path = lab_path(0.02);
    let start = Pose2::new(0.5, 1.0, 0.3);
    let mut c = Controller::new(&cfg, &robot, Pose2::default());
    let mut plant = Plant { pose: start, left: 0.0, right: 0.0, drive: Drive::from_config(&robot) };
    let mut noise = Noise(seed);
    let mut now = Stamp::from_secs_f64(1000.0);
    // The operator's approximate start pose (thesis §8): 1 cm and 1° off.
    c.command(now, &Command { stamp: now, pose_in_map: Pose2::new(0.51, 0.99, 0.3 + 0.017), seq: 1, kind: CommandKind::SetInitialPose as u32, ..Default::default() });
    c.path(now, &path);
    let heartbeat = |now: Stamp| Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, seq: 0, ..Default::default() };
    c.safety(now, &heartbeat(now));
    c.command(now, &Command { stamp: now, seq: 2, kind: CommandKind::Start as u32, ..Default::default() });
    // One scan in flight at a time, like the thesis's polled scans: taken at `scan`, its fix
    // lands `delay` later, and the next scan is taken then.
    let (mut scan_stamp, mut scan_pose) = (now, plant.pose);
    let mut fix_due = now.add_secs_f64(0.3 + 0.8 * noise.uniform());
    let (mut sum2, mut samples, mut max_dev) = (0.0, 0usize, 0.0f64);
    let (mut last_sign, mut sign_changes, mut omega_filtered) = (0.0f64, 0usize, 0.0);
    let (mut offset_side, mut swings) = (0.0f64, 0usize);
    let steps = (seconds / DT) as u64;
    let mut k = 0;
    while k < steps && c.state() != RunState::Done && c.state() != RunState::Fault {
        k += 1;
        now = now.add_nanos(1_000_000);
        if k % 100 == 0 {
            c.safety(now, &heartbeat(now));
        }
        if now >= fix_due {
            let pose_in_map = Pose2::new(scan_pose.x + noise.symmetric(0.005), scan_pose.y + noise.symmetric(0.005), scan_pose.theta + noise.symmetric(0.005));
            c.pose_fix(now, &PoseFix { scan_stamp, publish_stamp: now, pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, seq: k, ..Default::default() });
            (scan_stamp, scan_pose) = (now, plant.pose);
            fix_due = now.add_secs_f64(0.3 + 0.8 * noise.uniform());
        }
        let out = c.step(now, DT);
        let omega = plant.step(out.duty_left, out.duty_right);
        if c.state() == RunState::Following {
            omega_filtered += (omega - omega_filtered) * DT / 0.2;
            if k % 100 == 0 {
                let offset = offset_from_path(&path, plant.pose.x, plant.pose.y);
                let dev = offset.abs();
                if dev > 0.003 {
                    if offset.signum() != offset_side && offset_side != 0.0 {
                        swings += 1;
                    }
                    offset_side = offset.signum();
                }
                sum2 += dev * dev;
                samples += 1;
                max_dev = max_dev.max(dev);
                // Sign changes of the true yaw rate beyond a dead band: a wobble or an oscillation.
                if omega_filtered.abs() > 0.02 {
                    if omega_filtered.signum() != last_sign && last_sign != 0.0 {
                        sign_changes += 1;
                    }
                    last_sign = omega_filtered.signum();
                }
            }
        }
    }
    Run {
        final_state: c.state(),
        max_deviation_m: max_dev,
        rms_deviation_m: (sum2 / samples.max(1) as f64).sqrt(),
        omega_sign_changes: sign_changes,
        offset_swings: swings,
        goal_error_m: plant.pose.distance_to(&Pose2::new(2.0, 4.0, 0.0)),
        seconds: k as f64 * DT,
    }
}

#[test]
fn dual_loop_follows_the_lab_path_within_2_cm_and_simple_loop_oscillates() {
    // Three noise and dead-time sequences, so the result is not one lucky draw.
    for seed in [0x9e37_79b9_7f4a_7c15, 1, 42] {
        let dual = run(ControlMode::Dual, 600.0, seed);
        let simple = run(ControlMode::Simple, 600.0, seed);
        println!("seed {seed}\n dual:   {dual:?}\n simple: {simple:?}");
        assert_eq!(dual.final_state, RunState::Done, "{dual:?}");
        assert!(dual.seconds < 600.0, "{dual:?}");
        assert!(dual.max_deviation_m < 0.02, "dual loop left the path: {dual:?}");
        assert!(dual.goal_error_m < 0.05, "{dual:?}");
        // No oscillation across the path with the dual loop ...
        assert!(dual.offset_swings <= 1, "{dual:?}");
        // ... while the simple loop wobbles: far more yaw-rate reversals and a larger error.
        assert!(simple.rms_deviation_m > 2.0 * dual.rms_deviation_m, "simple {simple:?} vs dual {dual:?}");
        assert!(simple.omega_sign_changes > 3 * dual.omega_sign_changes.max(1), "simple {simple:?} vs dual {dual:?}");
        assert!(simple.max_deviation_m > 0.03, "{simple:?}");
    }
}
