//! `sim dataset` as a process: the log parses, poses are free, scans are the raycast of the truth.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::process::Command;

use shared_types::carmen::{read_log, Entry};
use sim::lidar::{self, LidarModel, STEPS};
use sim::scenario::Scenario;

fn run_dataset(scenario: &std::path::Path, extra: &[&str], out: &std::path::Path) {
    let status = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["dataset", "--scenario"])
        .arg(scenario)
        .args(["--poses", "20", "--seed", "5", "-o"])
        .arg(out)
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn noiseless_dataset_matches_the_raycast_of_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lab.clf");
    let scenario_path = common::repo().join("configs/scenarios/thesis_a_to_b.toml");
    run_dataset(&scenario_path, &["--range-noise", "0"], &out);
    let entries = read_log(&out).unwrap();
    assert_eq!(entries.len(), 60);
    let again = dir.path().join("again.clf");
    run_dataset(&scenario_path, &["--range-noise", "0"], &again);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap(), "same seed, same log");
    let scenario = Scenario::load(&scenario_path).unwrap();
    let mount = scenario.robot.laser.base_from_laser();
    let mut model = LidarModel::new(0.0, scenario.file.lidar.max_range_m, 0).unwrap();
    for chunk in entries.chunks(3) {
        let (Entry::Odom { pose: odom, .. }, Entry::TruePos { truth, timestamp, .. }, Entry::Laser(scan)) = (&chunk[0], &chunk[1], &chunk[2]) else {
            panic!("expected ODOM, TRUEPOS, RAWLASER1: {chunk:?}");
        };
        assert_eq!(odom, truth);
        assert!(scenario.world.footprint_free(*truth, *timestamp), "pose {truth:?} not free");
        assert_eq!(scan.ranges.len(), 682);
        assert!((scan.start_angle - lidar::step_angle(44)).abs() < 1e-6);
        let mut expected = [0u16; STEPS];
        let laser = truth.compose(&mount);
        model.sweep(&scenario.world, |s| (laser, timestamp + s as f64 * lidar::STEP_TIME_S), &mut expected);
        for (i, r) in scan.ranges.iter().enumerate() {
            // The log keeps mm resolution; poses are printed to 1 µm, so allow 2 mm.
            assert!((r * 1000.0 - expected[44 + i] as f64).abs() <= 2.0, "beam {i}: {r} vs {}", expected[44 + i]);
        }
    }
}

#[test]
fn scenario_boxes_appear_in_the_scans() {
    let dir = tempfile::tempdir().unwrap();
    let repo = common::repo();
    let scenario_path = dir.path().join("boxes.toml");
    let mut text = format!(
        "map = \"{}\"\nrobot = \"{}\"\nstart = {{ x = 0.5, y = 1.0, theta = 0.0 }}\ngoal = {{ x = 2.0, y = 4.0, theta = 0.0 }}\n",
        repo.join("maps/lab.yaml").display(),
        repo.join("configs/robot.toml").display()
    );
    for (x, y) in [(1.0, 3.5), (2.2, 1.8), (1.8, 4.5), (0.8, 0.4)] {
        text += &format!("[[obstacles]]\nshape = \"box\"\nsize = [0.3, 0.3]\nat = [{x}, {y}]\n");
    }
    std::fs::write(&scenario_path, text).unwrap();
    let with = dir.path().join("with.clf");
    run_dataset(&scenario_path, &["--range-noise", "0"], &with);
    let scenario = Scenario::load(&scenario_path).unwrap();
    let mount = scenario.robot.laser.base_from_laser();
    // Beams that differ from the empty map hit a box.
    let walls_only = sim::world::World::new(scenario.world.grid().clone(), vec![], &scenario.robot.geometry);
    let (mut hits, mut total) = (0, 0);
    for entry in read_log(&with).unwrap().chunks(3) {
        let (Entry::TruePos { truth, .. }, Entry::Laser(scan)) = (&entry[1], &entry[2]) else { panic!() };
        let laser = truth.compose(&mount);
        for (i, r) in scan.ranges.iter().enumerate() {
            let angle = laser.theta + lidar::step_angle(44 + i);
            let bare = walls_only.cast(laser.x, laser.y, angle, 0.0, 5.6).unwrap_or(0.0);
            total += 1;
            if (bare - r).abs() > 0.005 {
                hits += 1;
                assert!(*r < bare, "a box can only shorten a beam");
            }
        }
    }
    assert!(hits > total / 50, "only {hits} of {total} beams hit a box");
}

#[test]
fn the_boxes_scenario_hides_about_a_fifth_of_the_beams() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("boxes.clf");
    let scenario_path = common::repo().join("configs/scenarios/dataset_boxes.toml");
    let status = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["dataset", "--scenario"])
        .arg(&scenario_path)
        .args(["--poses", "200", "--seed", "9", "--range-noise", "0", "-o"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let scenario = Scenario::load(&scenario_path).unwrap();
    let walls_only = sim::world::World::new(scenario.world.grid().clone(), vec![], &scenario.robot.geometry);
    let mount = scenario.robot.laser.base_from_laser();
    let (mut hits, mut total) = (0usize, 0usize);
    for entry in read_log(&out).unwrap().chunks(3) {
        let (Entry::TruePos { truth, .. }, Entry::Laser(scan)) = (&entry[1], &entry[2]) else { panic!() };
        let laser = truth.compose(&mount);
        for (i, r) in scan.ranges.iter().enumerate() {
            let bare = walls_only.cast(laser.x, laser.y, laser.theta + lidar::step_angle(44 + i), 0.0, 5.6).unwrap_or(0.0);
            total += 1;
            hits += usize::from((bare - r).abs() > 0.005);
        }
    }
    let fraction = hits as f64 / total as f64;
    println!("{:.1} % of beams hit a box", 100.0 * fraction);
    assert!((0.15..=0.28).contains(&fraction), "{fraction}");
}
