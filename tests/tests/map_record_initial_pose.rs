//! `robot map record` and the initial pose (issue 12): no recorded scan may carry a pose other
//! than rt-loop's model pose at its stamp. The recorder sets the scenario's start pose once
//! rt-loop is up; rt-loop applies it a cycle later, and scans stamped around it went into the
//! recording at the origin (perception had no model pose for them and wrote zeros), 1.1 m from
//! the start: the map was drawn that far off. Real processes, a real recording; the robot
//! stands, so the model pose at a scan's stamp is the newest odometry row before it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::process::Command;
use std::time::Duration;

use recording::McapFile;
use serde::Deserialize;
use system_tests::{bin, repo, run_with_timeout, unique_prefix};

#[derive(Deserialize)]
struct Pose {
    x: f64,
    y: f64,
    theta: f64,
}

#[derive(Deserialize)]
struct Scan {
    scan_stamp: u64,
    guess_in_map: Pose,
}

#[derive(Deserialize)]
struct OdometryRow {
    stamp: u64,
    x: f64,
    y: f64,
    theta: f64,
}

#[derive(Deserialize)]
struct Cmd {
    kind: u32,
    stamp: u64,
}

#[test]
fn every_recorded_scan_carries_the_model_pose_at_its_stamp() {
    for name in ["sim", "perception", "rt-loop"] {
        bin(name);
    }
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("still.mcap");
    let mut command = Command::new(bin("robot"));
    command.current_dir(repo()).args(["--prefix", &unique_prefix("maprec"), "map", "record", "configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--duration", "2", "-o"]).arg(&mcap);
    let out = run_with_timeout(command, Duration::from_secs(120));
    assert!(out.status.success(), "robot map record: {}\n{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));

    let file = McapFile::open(&mcap).unwrap();
    let (mut scans, mut odometry, mut initial) = (Vec::<Scan>::new(), Vec::<OdometryRow>::new(), None);
    file.for_each_message(|m| {
        match m.topic {
            "robot/scan" => scans.push(m.decode()?),
            "robot/odometry" => odometry.extend(m.records::<OdometryRow>()?),
            "robot/command" => {
                let c: Cmd = m.decode()?;
                if c.kind == 4 {
                    initial = Some(c.stamp);
                }
            }
            _ => {}
        }
        Ok(())
    })
    .unwrap();
    odometry.sort_by_key(|o| o.stamp);
    let initial = initial.expect("the recorder sent no initial pose");
    let after = scans.iter().filter(|s| s.scan_stamp > initial).count();
    assert!(after >= 10, "{after} scans after the initial pose in 2 s of mapping (expected ~20)");
    for s in &scans {
        let i = odometry.partition_point(|o| o.stamp <= s.scan_stamp);
        assert!(i > 0, "scan {} stamped before rt-loop's first odometry: it has no model pose, yet was recorded", s.scan_stamp);
        let o = &odometry[i - 1];
        let (g, d) = (&s.guess_in_map, (s.guess_in_map.x - o.x).hypot(s.guess_in_map.y - o.y));
        // Standing, the local scan match moves the pose by millimetres; the race was 1.1 m.
        assert!(
            d < 0.05 && (g.theta - o.theta).abs() < 0.05,
            "scan stamped {} ns ({:+.1} ms from the initial pose) recorded at ({:.3}, {:.3}, {:.3}), rt-loop's model at ({:.3}, {:.3}, {:.3})",
            s.scan_stamp,
            (s.scan_stamp as f64 - initial as f64) * 1e-6,
            g.x, g.y, g.theta, o.x, o.y, o.theta
        );
    }
}
