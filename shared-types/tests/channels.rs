//! Every channel: its payload layout, a publish → receive round trip over `local::Service`, and
//! one round trip over `ipc::Service` between two real processes.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::*;
use shared_types::{Channel, Pose2, Stamp};

fn unique_prefix(tag: &str) -> String {
    format!("test-{tag}-{}-{}", std::process::id(), Stamp::now().nanos)
}

fn round_trip_local<T: Channel + Clone + PartialEq>(value: T) {
    let node = NodeBuilder::new().create::<local::Service>().unwrap();
    let prefix = unique_prefix("local");
    let service = open::<local::Service, T>(&node, &prefix).unwrap();
    // Both sides open through `open`, so the second open must accept the limits the first set.
    let same = open::<local::Service, T>(&node, &prefix).unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = same.subscriber_builder().create().unwrap();
    publisher.loan_uninit().unwrap().write_payload(value.clone()).send().unwrap();
    let sample = subscriber.receive().unwrap().expect("a sample");
    assert!(*sample.payload() == value, "{} came back changed", T::SPEC.name);
}

#[test]
fn every_channel_round_trips_locally() {
    let pose = Pose2::new(1.5, -2.25, 0.75);
    let stamp = Stamp::from_nanos(123_456_789);
    round_trip_local(Odometry { stamp, pose_in_map: pose, v: 0.1, omega: -0.2, seq: 7, run_state: 2, reserved: [0; 7] });
    round_trip_local(PoseFix { scan_stamp: stamp, scan_received_stamp: stamp, publish_stamp: stamp, pose_in_map: pose, rms_m: 0.01, inlier_ratio: 0.9, seq: 3, degenerate: true, reset: false, reserved: [0; 6] });
    let mut path = Box::new(TimedPath::EMPTY);
    path.plan_id = 9;
    path.len = PATH_CAPACITY as u32;
    path.points[PATH_CAPACITY - 1] = PathPoint { x: 2.0, y: 4.0, t: 99.5 };
    round_trip_local(*path);
    round_trip_local(Safety { scan_stamp: stamp, publish_stamp: stamp, nearest_m: 0.2, beams_inside: 6, flags: 5, seq: 1, too_close: true, no_path_reason: 7, blocked_at: [1.5, -2.0], ..Default::default() });
    round_trip_local(Command::new(CommandKind::SetGoal, pose, 4));
    round_trip_local(Status { stamp, run_state: 4, cycles: 1000, plan_id: 2, ..Default::default() });
    let mut batch = Box::new(TimingBatch::EMPTY);
    batch.len = 3;
    batch.records[2].wake = stamp;
    round_trip_local(*batch);
    let mut scan = Box::new(ScanRecord::EMPTY);
    scan.rms_m = 0.0; // NaN never equals itself
    scan.ranges_len = 682;
    scan.ranges_mm[681] = 4095;
    scan.obstacles[10] = [1.0, 2.0];
    round_trip_local(*scan);
    round_trip_local(MotorDuties { stamp, duty_left: 0.25, duty_right: 0.75, seq: 11 });
    round_trip_local(EncoderCounts { stamp, left_pulses: -3570, right_pulses: 3570 });
    round_trip_local(Truth { stamp, pose_in_map: pose, collisions: 2, ..Default::default() });
}

#[test]
fn payload_layouts_are_fixed() {
    use std::mem::{align_of, size_of};
    // Sizes are part of the contract between processes built separately: a change here must be
    // deliberate (and `type_name` pins the name, not the layout).
    assert_eq!(size_of::<Stamp>(), 8);
    assert_eq!(size_of::<Pose2>(), 24);
    assert_eq!(size_of::<Odometry>(), 64);
    assert_eq!(size_of::<PoseFix>(), 80);
    assert_eq!(size_of::<PathPoint>(), 24);
    assert_eq!(size_of::<TimedPath>(), 64 + 24 * PATH_CAPACITY);
    // 56: the no-path reason and where unknown obstacles block the way (issue #16).
    assert_eq!(size_of::<Safety>(), 56);
    assert_eq!(size_of::<Command>(), 64);
    assert_eq!(size_of::<MotorDuties>(), 32);
    assert_eq!(size_of::<EncoderCounts>(), 24);
    // 80: the measured step and its flags (issue #17).
    assert_eq!(size_of::<CycleRecord>(), 80);
    assert_eq!(size_of::<TimingBatch>(), 8 + 80 * TIMING_BATCH);
    for align in [align_of::<Odometry>(), align_of::<TimedPath>(), align_of::<ScanRecord>(), align_of::<Truth>()] {
        assert_eq!(align, 8);
    }
    // 50 m at 1 cm spacing plus both ends fits (issue: foundation); the URG-04LX has 769 steps.
    const _: () = assert!(PATH_CAPACITY >= 5001 && SCAN_CAPACITY >= 769);
}

#[test]
fn type_names_are_pinned_and_services_distinct() {
    let names = [
        unsafe { <Odometry as ZeroCopySend>::type_name() },
        unsafe { <PoseFix as ZeroCopySend>::type_name() },
        unsafe { <TimedPath as ZeroCopySend>::type_name() },
        unsafe { <Safety as ZeroCopySend>::type_name() },
        unsafe { <Command as ZeroCopySend>::type_name() },
        unsafe { <Status as ZeroCopySend>::type_name() },
        unsafe { <TimingBatch as ZeroCopySend>::type_name() },
        unsafe { <ScanRecord as ZeroCopySend>::type_name() },
        unsafe { <MotorDuties as ZeroCopySend>::type_name() },
        unsafe { <EncoderCounts as ZeroCopySend>::type_name() },
        unsafe { <Truth as ZeroCopySend>::type_name() },
    ];
    for name in names {
        // Pinned names do not depend on the crate's module path.
        assert!(!name.contains("shared_types"), "{name} is not pinned");
    }
    let mut services: Vec<_> = ALL.iter().map(|s| s.name).collect();
    services.sort();
    services.dedup();
    assert_eq!(services.len(), ALL.len());
    assert_eq!(Odometry::SPEC.service_name("run7"), "run7/robot/odometry");
    assert_eq!(Odometry::SPEC.service_name(""), "robot/odometry");
}

#[test]
fn path_check_rejects_bad_paths() {
    let mut path = Box::new(TimedPath::EMPTY);
    assert!(path.check().is_err(), "an empty path");
    path.plan_id = 1;
    path.len = 2;
    path.points[1] = PathPoint { x: 1.0, y: 0.0, t: 1.0 };
    assert!(path.check().is_ok());
    path.points[1].t = -1.0;
    assert_eq!(path.check(), Err("path times decrease"));
    path.points[1] = PathPoint { x: f64::NAN, y: 0.0, t: 1.0 };
    assert_eq!(path.check(), Err("non-finite path point"));
    path.len = PATH_CAPACITY as u32 + 1;
    assert_eq!(path.check(), Err("path length out of range"));
}

/// Child half of the ipc test: publishes odometry under the prefix it is given until killed.
#[test]
#[ignore = "run by ipc_round_trip_between_processes as a child process"]
fn ipc_child_publisher() {
    let Ok(prefix) = std::env::var("SHARED_TYPES_IPC_PREFIX") else { return };
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let service = open::<ipc::Service, Odometry>(&node, &prefix).unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seq = 0;
    while Instant::now() < deadline {
        seq += 1;
        let odom = Odometry { stamp: Stamp::now(), pose_in_map: Pose2::new(1.0, 2.0, 3.0), seq, ..Default::default() };
        publisher.loan_uninit().unwrap().write_payload(odom).send().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn ipc_round_trip_between_processes() {
    let prefix = unique_prefix("ipc");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let service = open::<ipc::Service, Odometry>(&node, &prefix).unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "ipc_child_publisher", "--ignored", "--nocapture"])
        .env("SHARED_TYPES_IPC_PREFIX", &prefix)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut received = None;
    while Instant::now() < deadline && received.is_none() {
        if let Some(sample) = subscriber.receive().unwrap() {
            received = Some(*sample.payload());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
    let odom = received.expect("no odometry from the child process within 10 s");
    assert_eq!(odom.pose_in_map, Pose2::new(1.0, 2.0, 3.0));
    assert!(odom.seq >= 1);
    // The stamp comes from the other process's CLOCK_MONOTONIC: the same clock as ours.
    let age = Stamp::now().secs_since(odom.stamp);
    assert!((0.0..10.0).contains(&age), "stamp age {age} s: clocks disagree");
}
