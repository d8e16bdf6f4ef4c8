//! End-to-end on real maps (issue 18): the real `robot run` with perception localising on a
//! coarse 5 cm map while the simulator keeps its 1 cm world, and a drive on the Nav2 depot map
//! itself (a ROS-made 5 cm grid). Each arrives within 2 cm / 1° (true pose), no collision.
//! Run each alone: `cargo test -p system-tests --test e2e_real_maps -- NAME --exact`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::time::Duration;

use system_tests::{robot_run, summary_f64 as f, unique_prefix};


/// The verdicts both runs share: done, success (the launcher's own 2 cm / 1° on the true pose),
/// no collision, no fault.
fn arrived(out: &std::process::Output, s: &serde_json::Value) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stderr}\n{s:#}");
    assert!(out.status.success(), "robot run failed: {stderr}");
    assert_eq!(s["outcome"], "done", "{}", s["failure"]);
    assert_eq!(s["success"], true, "{}", s["failure"]);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["faults"], 0, "faults: {}", s["fault_reasons"]);
    assert!(f(s, "final_position_error_m") <= 0.02, "final position error {} m", f(s, "final_position_error_m"));
    assert!(f(s, "final_heading_error_deg") <= 1.0, "final heading error {}°", f(s, "final_heading_error_deg"));
}

/// (a) The thesis run with perception on `maps/lab-5cm.yaml`; the simulator keeps the 1 cm lab.
#[test]
fn thesis_run_on_the_5cm_lab_map() {
    let prefix = unique_prefix("lab5cm");
    let (out, s) = robot_run(
        &["configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--perception-map", "maps/lab-5cm.yaml", "--timeout", "240", "--prefix", &prefix],
        Duration::from_secs(400),
    );
    arrived(&out, &s);
    assert_eq!(s["map"].as_str().map(|m| m.ends_with("maps/lab-5cm.yaml")), Some(true), "perception ran on {}", s["map"]);
    assert!(f(&s, "driven_distance_m") > 3.0, "the robot hardly moved");
}

/// (b) The Nav2 depot map itself, (2, 2, 0) → (12, 8, 0): arrives without a replan (nothing in
/// that world is unknown: a replan means walls were taken for obstacles) and without going LOST:
/// its open floor gives scans of 45–49 points, which must not stand the robot. Since session 9
/// tracking proves such scans by the global few-point rule (issue 13, `localize/few_points.rs`);
/// a scan it cannot prove leaves the robot to rt-loop's bounded dead reckoning (issue 18, tested
/// on its own in `rt-loop/tests/dead_reckoning.rs`), so either may carry it here.
#[test]
fn depot_drive_on_the_nav2_map() {
    let prefix = unique_prefix("depot");
    let (out, s) = robot_run(&["configs/scenarios/depot_a_to_b.toml", "--config-dir", "configs/fast", "--timeout", "400", "--prefix", &prefix], Duration::from_secs(600));
    arrived(&out, &s);
    assert_eq!(s["replans"], 0, "walls taken for obstacles");
    assert_eq!(s["lost"], 0, "went LOST on the open floor");
    eprintln!("dead reckoning episodes: {} (max {} m)", s["dead_reckoning_episodes"], s["dead_reckoning_m_max"]);
    assert!(f(&s, "planned_path_length_m") > 10.0, "planned {} m", f(&s, "planned_path_length_m"));
    assert!(f(&s, "driven_distance_m") > 10.0, "drove {} m", f(&s, "driven_distance_m"));
}
