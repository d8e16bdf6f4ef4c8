//! End-to-end: the real `robot run` starts the real sim, perception and rt-loop, which close the
//! loop in real time over iceoryx2 and a pty (issue: bring-up, tests 1 and 7).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::time::Duration;

use system_tests::{repo, robot_run, summary_f64 as f, unique_prefix};


/// Test 1: thesis A → B at 10× the thesis's limits.
#[test]
fn thesis_a_to_b_at_ten_times_the_speed() {
    let prefix = unique_prefix("thesis");
    let (out, s) = robot_run(&["configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--timeout", "240", "--prefix", &prefix], Duration::from_secs(400));
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stderr}\n{s:#}");
    assert!(out.status.success(), "robot run failed: {stderr}");
    assert_eq!(s["outcome"], "done");
    assert_eq!(s["success"], true);
    assert_eq!(s["collisions"], 0);
    assert_eq!((&s["faults"], &s["resumes"]), (&serde_json::json!(0), &serde_json::json!(0)), "faults {} / resumes {}", s["fault_reasons"], s["resume_reasons"]);
    assert_eq!(s["map"].as_str().map(|m| m.ends_with("maps/lab.yaml")), Some(true), "{}", s["map"]);
    assert!(f(&s, "final_position_error_m") <= 0.01, "final position error {} m", f(&s, "final_position_error_m"));
    assert!(f(&s, "final_heading_error_deg") <= 1.0, "final heading error {}°", f(&s, "final_heading_error_deg"));
    // The planner keeps the centre 0.43 m from walls; the real path may come 5 cm closer.
    assert!(f(&s, "min_center_clearance_m") >= 0.43 - 0.05, "centre came {} m from a wall", f(&s, "min_center_clearance_m"));
    assert!(f(&s, "driven_distance_m") > 3.0, "the robot hardly moved");
}

/// Test 7: a bad scenario or config: a clear error, exit non-zero, nothing started.
#[test]
fn bad_scenario_or_config_moves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("typo.toml");
    let text = std::fs::read_to_string(repo().join("configs/scenarios/thesis_a_to_b.toml")).unwrap();
    let text = text.replace("map = \"../../maps/lab.yaml\"", &format!("map = \"{}\"", repo().join("maps/lab.yaml").display()));
    let text = text.replace("robot = \"../robot.toml\"", &format!("robot = \"{}\"", repo().join("configs/robot.toml").display()));
    std::fs::write(&scenario, text.replace("seed = 1", "seed = 1\nspeeed = 3")).unwrap();
    let prefix = unique_prefix("bad");
    let (out, _) = robot_run(&[scenario.to_str().unwrap(), "--prefix", &prefix], Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("typo.toml") && stderr.contains("speeed"), "{stderr}");
    assert!(!stderr.contains("ready"), "a process was started: {stderr}");
    assert!(!std::env::temp_dir().join(format!("robot-{prefix}")).exists(), "the launcher got as far as a run directory");

    let configs = dir.path().join("configs");
    std::fs::create_dir(&configs).unwrap();
    for name in ["robot.toml", "perception.toml"] {
        std::fs::copy(repo().join("configs/fast").join(name), configs.join(name)).unwrap();
    }
    let perception = std::fs::read_to_string(configs.join("perception.toml")).unwrap();
    std::fs::write(configs.join("perception.toml"), perception.replace("../../maps/lab.yaml", repo().join("maps/lab.yaml").to_str().unwrap())).unwrap();
    let rt = std::fs::read_to_string(repo().join("configs/fast/rt-loop.toml")).unwrap();
    std::fs::write(configs.join("rt-loop.toml"), rt.replace("kp_v = 3.0", "kp_v = -3.0")).unwrap();
    let (out, _) = robot_run(&["configs/scenarios/thesis_a_to_b.toml", "--config-dir", configs.to_str().unwrap(), "--prefix", &prefix], Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("rt-loop.toml") && stderr.contains("control.kp_v") && stderr.contains("≥ 0"), "{stderr}");
    assert!(!stderr.contains("ready"), "a process was started: {stderr}");

    // A perception map that does not load is named before anything starts.
    let bad_map = dir.path().join("built.yaml");
    std::fs::write(&bad_map, "image: built.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n").unwrap();
    let (out, _) = robot_run(&["configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--perception-map", bad_map.to_str().unwrap(), "--prefix", &prefix], Duration::from_secs(120));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--perception-map") && stderr.contains("built.yaml"), "{stderr}");
    assert!(!stderr.contains("ready"), "a process was started: {stderr}");
}

/// Test 1 at the thesis's own limits (22.5 mm/s): a long run, on demand:
/// `cargo test -p system-tests --test e2e_thesis -- --ignored`.
#[test]
#[ignore = "about 7½ minutes; run on demand with --ignored"]
fn thesis_a_to_b_at_the_thesis_speed() {
    let prefix = unique_prefix("thesis-slow");
    let (out, s) = robot_run(&["configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs", "--timeout", "1800", "--prefix", &prefix], Duration::from_secs(2000));
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stderr}\n{s:#}");
    assert!(out.status.success(), "robot run failed: {stderr}");
    assert_eq!(s["collisions"], 0);
    assert_eq!((&s["faults"], &s["resumes"]), (&serde_json::json!(0), &serde_json::json!(0)), "faults {} / resumes {}", s["fault_reasons"], s["resume_reasons"]);
    assert!(f(&s, "final_position_error_m") <= 0.01);
    assert!(f(&s, "final_heading_error_deg") <= 1.0);
}
