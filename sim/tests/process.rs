//! The `sim` process end to end: its pty serves raycast scans that perception's lidar driver
//! decodes to exactly the ranges of the world; `sim/motor` duties move the truth; SIGTERM stops it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use perception::lidar::LidarDriver;
use shared_types::channels::{EncoderCounts, MotorDuties, Truth};
use shared_types::config::perception::Lidar;
use shared_types::Stamp;
use sim::lidar::{LidarModel, FIRST_STEP, LAST_STEP, STEPS, STEP_TIME_S};
use sim::scenario::Scenario;

fn driver_config(device: &std::path::Path) -> Lidar {
    Lidar {
        device: device.to_path_buf(),
        baud_rate: 115_200,
        first_step: FIRST_STEP as u32,
        last_step: LAST_STEP as u32,
        cluster: 1,
        stall_periods: 5,
        reconnect_initial_s: 0.1,
        reconnect_max_s: 1.0,
    }
}

#[test]
fn driver_decodes_the_raycast_ranges() {
    common::with_timeout(120, || {
        let dir = tempfile::tempdir().unwrap();
        let extra = "[lidar]\nrange_noise_m = 0.0\nmax_range_m = 2.0\n[[obstacles]]\nname = \"crate\"\nshape = \"box\"\nsize = [0.4, 0.3]\nat = [1.5, 2.0]\n";
        let path = common::lab_scenario(dir.path(), "pty", extra);
        let scenario = Scenario::load(&path).unwrap();
        let mut sim = common::SimProcess::start(&path, &format!("simtest{}a", std::process::id()));
        // The robot stands still at the start (no duties), so every step sees the same pose.
        let laser = scenario.start().compose(&scenario.robot.laser.base_from_laser());
        let mut model = LidarModel::new(0.0, 2.0, 0).unwrap();
        let mut expected = [0u16; STEPS];
        model.sweep(&scenario.world, |s| (laser, 10.0 + s as f64 * STEP_TIME_S), &mut expected);
        assert!(expected[FIRST_STEP..=LAST_STEP].contains(&0), "max range 2 m leaves some beams without return");

        let mut driver = LidarDriver::new(driver_config(&sim.lidar));
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut scans = 0;
        while scans < 3 {
            assert!(Instant::now() < deadline, "driver got {scans} scans; last error {:?}", driver.last_error());
            if let Some(scan) = driver.poll(Duration::from_millis(500)) {
                assert_eq!(scan.first_step as usize, FIRST_STEP);
                assert_eq!(scan.ranges(), &expected[FIRST_STEP..=LAST_STEP]);
                scans += 1;
            }
        }
        drop(driver);
        assert!(sim.terminate().success());
    });
}

#[test]
fn duties_drive_the_truth_and_sigterm_stops_cleanly() {
    common::with_timeout(120, || {
        let dir = tempfile::tempdir().unwrap();
        let path = common::lab_scenario(dir.path(), "drive", "[encoder]\nenabled = true\n");
        let prefix = format!("simtest{}b", std::process::id());
        let link = dir.path().join("override-lidar");
        let robot = common::repo().join("configs/robot.toml");
        let mut sim = common::SimProcess::start_with(&path, &prefix, &["--lidar-link".as_ref(), link.as_os_str(), "--robot".as_ref(), robot.as_os_str()]);
        assert_eq!(sim.lidar, link, "--lidar-link overrides emulator.link_path");
        assert!(link.exists());
        let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
        let motor = shared_types::channel::open::<ipc::Service, MotorDuties>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
        let truth = shared_types::channel::open::<ipc::Service, Truth>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
        let encoder = shared_types::channel::open::<ipc::Service, EncoderCounts>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
        let begin = Instant::now();
        let (mut last_truth, mut last_pulses) = (None, None);
        let mut seq = 0;
        while begin.elapsed() < Duration::from_secs(3) {
            let duties = MotorDuties { stamp: Stamp::now(), duty_left: 0.1, duty_right: 0.1, seq };
            seq += 1;
            motor.loan_uninit().unwrap().write_payload(duties).send().unwrap();
            while let Some(s) = truth.receive().unwrap() {
                last_truth = Some(*s.payload());
            }
            while let Some(s) = encoder.receive().unwrap() {
                last_pulses = Some(*s.payload());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let t = last_truth.expect("no sim/truth received");
        let e = last_pulses.expect("no sim/encoder received");
        let moved = t.pose_in_map.distance_to(&shared_types::Pose2::new(0.5, 1.0, 0.0));
        // Duty 0.1 is 0.071 m/s commanded, 94.5 % of it reaches the floor: ~0.15–0.2 m in 3 s.
        assert!(moved > 0.08 && moved < 0.25, "moved {moved} m");
        let heading = (t.pose_in_map.y - 1.0).atan2(t.pose_in_map.x - 0.5);
        assert!((heading - std::f64::consts::FRAC_PI_4).abs() < 0.1, "drove at {heading} rad");
        assert!(e.left_pulses > 0 && e.right_pulses > 0);
        assert_eq!((t.duty_left, t.duty_right), (0.1, 0.1));
        assert_eq!(t.collisions, 0);
        assert!(t.clearance_m > 0.0 && t.min_clearance_m <= t.clearance_m + 1e-9);
        assert!(sim.terminate().success());
        assert!(!sim.lidar.exists(), "the pty symlink is removed on exit");
    });
}

#[test]
fn a_real_time_crash_is_reported_on_the_truth_channel_and_sigint_stops() {
    common::with_timeout(120, || {
        let dir = tempfile::tempdir().unwrap();
        let path = common::lab_scenario(dir.path(), "crash", "");
        // Facing the long table (y = 2.2) with the front edge 8.5 cm short of it.
        let text = std::fs::read_to_string(&path).unwrap().replace("start = { x = 0.5, y = 1.0, theta = 0.7853981633974483 }", "start = { x = 0.8, y = 1.9, theta = 1.5707963267948966 }");
        std::fs::write(&path, text).unwrap();
        let prefix = format!("simtest{}c", std::process::id());
        let mut sim = common::SimProcess::start(&path, &prefix);
        let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
        let motor = shared_types::channel::open::<ipc::Service, MotorDuties>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
        let truth = shared_types::channel::open::<ipc::Service, Truth>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
        let begin = Instant::now();
        let mut last = None;
        while begin.elapsed() < Duration::from_secs(30) {
            let duties = MotorDuties { stamp: Stamp::now(), duty_left: 0.1, duty_right: 0.1, seq: 1 };
            motor.loan_uninit().unwrap().write_payload(duties).send().unwrap();
            while let Some(s) = truth.receive().unwrap() {
                last = Some(*s.payload());
            }
            if last.is_some_and(|t: Truth| t.collisions > 0 && t.scenario_time_s > t.last_collision_stamp.secs_since(sim_start(&t)) + 0.5) {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let t = last.expect("no truth");
        assert_eq!(t.collisions, 1, "pushing on against the table is one contact: {t:?}");
        assert!((t.last_collision_pose.y + 0.215 - 2.2).abs() < 0.02, "contact at base y = {}", t.last_collision_pose.y);
        assert_eq!(t.clearance_m, 0.0);
        // SAFETY: signalling our own child.
        unsafe { libc::kill(sim.child.id() as i32, libc::SIGINT) };
        let deadline = Instant::now() + Duration::from_secs(10);
        let status = loop {
            if let Some(s) = sim.child.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "sim ignored SIGINT");
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(status.success());
    });
}

/// Host time of scenario time 0 for a truth message.
fn sim_start(t: &Truth) -> Stamp {
    t.stamp.add_secs_f64(-t.scenario_time_s)
}
