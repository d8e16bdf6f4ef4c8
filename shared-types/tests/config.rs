//! The shipped configs load, and every kind of bad input gives an error naming the file, the key,
//! the line and the reason.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::{Path, PathBuf};

use shared_types::config::{self, repo_configs_dir, ConfigError, PerceptionConfig, RobotConfig, RtLoopConfig};

fn shipped(name: &str) -> (PathBuf, String) {
    let path = repo_configs_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

/// Parses `text` as if it were the file `name` in `configs/` (so relative paths resolve).
fn parse_as<T: serde::de::DeserializeOwned + config::Validate>(name: &str, text: &str) -> ConfigError {
    let path = repo_configs_dir().join(name);
    match config::parse::<T>(&path, text) {
        Ok(_) => panic!("{name}: bad input was accepted"),
        Err(e) => e,
    }
}

fn replace(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture text `{from}` not in the config");
    text.replacen(from, to, 1)
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn shipped_configs_load_with_thesis_values() {
    let robot: RobotConfig = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    assert_eq!(robot.geometry.track_m, 0.370);
    assert_eq!(robot.drive.gear_ratio, 14.0);
    assert_eq!(robot.drive.encoder_pulses_per_motor_rev, 255);
    let rt: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    assert_eq!(rt.cycle.rate_hz, 1000.0);
    assert_eq!((rt.control.kp_v, rt.control.kd_v, rt.control.kp_omega, rt.control.kd_omega), (3.0, 7.0, 1.0, 7.0));
    // Thesis §8: a_max = v/2, ω_max = 2v/B1, α_max = ω/2.
    let l = &rt.limits;
    assert!((l.a_max_mps2 - l.v_max_mps / 2.0).abs() < 1e-9);
    assert!((l.omega_max_radps - 2.0 * l.v_max_mps / robot.geometry.track_m).abs() < 1e-4);
    assert!((l.alpha_max_radps2 - l.omega_max_radps / 2.0).abs() < 1e-4);
    rt.check_against_robot(&robot).unwrap();
    let p: PerceptionConfig = config::load(&repo_configs_dir().join("perception.toml")).unwrap();
    assert_eq!(p.filters.median_window, 5);
    assert_eq!(p.icp.max_iterations, 30);
    assert_eq!(p.too_close.max_beams, 5);
    assert_eq!(p.planner.safety_distance_m, 0.43);
    assert!(p.map_yaml(&repo_configs_dir()).is_file());
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let (_, text) = shipped("robot.toml");
    let bad = replace(&text, "gear_ratio = 14.0", "gear_ratio = 14.0\ngear_ratoi = 14.0");
    let e = parse_as::<RobotConfig>("robot.toml", &bad);
    assert!(e.reason.contains("unknown field `gear_ratoi`"), "{e}");
    assert_eq!(e.key.as_deref(), Some("drive.gear_ratoi"), "{e}");
    assert_eq!(e.line, Some(line_of(&bad, "gear_ratoi")));
    assert!(e.to_string().starts_with(&format!("{}:", repo_configs_dir().join("robot.toml").display())), "{e}");
}

#[test]
fn wrong_type_is_named_with_its_line() {
    let (_, text) = shipped("rt-loop.toml");
    let bad = replace(&text, "kp_v = 3.0", "kp_v = \"three\"");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("control.kp_v"), "{e}");
    assert_eq!(e.line, Some(line_of(&bad, "kp_v =")));
    assert!(e.reason.contains("invalid type"), "{e}");
}

#[test]
fn missing_key_names_the_key_and_its_table() {
    let (_, text) = shipped("robot.toml");
    let bad = replace(&text, "wheel_radius_m = 0.085", "");
    let e = parse_as::<RobotConfig>("robot.toml", &bad);
    assert!(e.reason.contains("missing field `wheel_radius_m`"), "{e}");
    assert_eq!(e.key.as_deref(), Some("drive"), "{e}");
    assert!(e.line.is_some());
}

#[test]
fn out_of_range_value_is_named_with_its_line() {
    let (_, text) = shipped("rt-loop.toml");
    let bad = replace(&text, "rate_hz = 1000.0", "rate_hz = 0.0");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("cycle.rate_hz"));
    assert_eq!(e.line, Some(line_of(&bad, "rate_hz")));
    assert!(e.reason.contains("must be in [1, 10000]"), "{e}");

    let bad = replace(&text, "priority = 80", "priority = 120");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.priority"), "{e}");

    // A fifth of the 1 ms period at most; negative is not a number of µs.
    let bad = replace(&text, "wake_spin_us = ", "wake_spin_us = 201 #");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.wake_spin_us"), "{e}");
    assert!(e.reason.contains("at most a fifth of the cycle period (200 µs), got 201"), "{e}");
    let bad = replace(&text, "wake_spin_us = ", "wake_spin_us = -5 #");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert!(e.to_string().contains("wake_spin_us"), "{e}");
    // The removed poll window is refused by name, not ignored.
    let bad = replace(&text, "wake_spin_us = ", "relay_poll_window_us = 200\nwake_spin_us = ");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert!(e.to_string().contains("relay_poll_window_us"), "{e}");

    let bad = replace(&text, "scan_poll_cap_us = 5000 ", "scan_poll_cap_us = 50 ");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.scan_poll_cap_us"), "{e}");
    assert!(e.reason.contains("100…20000"), "{e}");

    let bad = replace(&text, "scan_poll_gap_us = 20000 ", "scan_poll_gap_us = 10000 ");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.scan_poll_gap_us"), "{e}");
    assert!(e.reason.contains("4 × scan_poll_cap_us (20000 µs)"), "{e}");

    let bad = replace(&text, "relay_core = 0 ", "relay_core = -1 ");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert!(e.to_string().contains("relay_core"), "{e}");

    // The backup relay: a CPU number, and not the main relay's core (relay_core = 0 shipped).
    let bad = replace(&text, "relay_core = 0 ", "relay_core = 0\nbackup_relay_core = 0 #");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.backup_relay_core"), "{e}");
    assert!(e.reason.contains("must differ from the main relay's core"), "{e}");
    let bad = replace(&text, "relay_core = 0 ", "relay_core = 0\nbackup_relay_core = 1024 #");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("realtime.backup_relay_core"), "{e}");
    let bad = replace(&text, "relay_core = 0 ", "relay_core = 0\nbackup_relay_core = \"one\" #");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert!(e.to_string().contains("backup_relay_core"), "{e}");

    let (_, text) = shipped("perception.toml");
    let bad = replace(&text, "median_window = 5", "median_window = 4");
    let e = parse_as::<PerceptionConfig>("perception.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("filters.median_window"));
    assert!(e.reason.contains("odd"), "{e}");

    let bad = replace(&text, "\ncores = [1]", "\ncores = [1, 1]");
    let e = parse_as::<PerceptionConfig>("perception.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("threads.cores"), "{e}");
    assert!(e.reason.contains("listed twice"), "{e}");

    let bad = replace(&text, "search_cores = [0]", "search_cores = [4096]");
    let e = parse_as::<PerceptionConfig>("perception.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("threads.search_cores"), "{e}");
    assert!(e.reason.contains("below 1024"), "{e}");
}

#[test]
fn inconsistent_limits_are_rejected() {
    let (_, text) = shipped("rt-loop.toml");
    let bad = replace(&text, "wheel_speed_max_mps = 0.0675", "wheel_speed_max_mps = 0.01");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("limits.wheel_speed_max_mps"));
    assert!(e.reason.contains("never reach v_max"), "{e}");
    // A wheel-speed limit the motors cannot reach (n_max 140 rpm → 0.089 m/s).
    let fast = replace(&text, "wheel_speed_max_mps = 0.0675", "wheel_speed_max_mps = 0.675");
    let rt: RtLoopConfig = config::parse(&repo_configs_dir().join("rt-loop.toml"), &fast).unwrap();
    let robot: RobotConfig = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let reason = rt.check_against_robot(&robot).unwrap_err();
    assert!(reason.contains("exceeds what the motors can do"), "{reason}");
}

#[test]
fn non_finite_number_is_rejected() {
    let (_, text) = shipped("rt-loop.toml");
    let bad = replace(&text, "kd_omega = 7.0", "kd_omega = nan");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("control.kd_omega"));
    assert_eq!(e.line, Some(line_of(&bad, "kd_omega")));
    assert!(e.reason.contains("finite"), "{e}");
    let (_, text) = shipped("robot.toml");
    let bad = replace(&text, "track_m = 0.370", "track_m = inf");
    let e = parse_as::<RobotConfig>("robot.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("geometry.track_m"));
}

#[test]
fn missing_file_is_named() {
    let path = Path::new("/nonexistent/robot.toml");
    let e = config::load::<RobotConfig>(path).unwrap_err();
    assert_eq!(e.file, path);
    assert!(e.reason.contains("cannot read"), "{e}");
    assert!(e.to_string().contains("/nonexistent/robot.toml"));
}

#[test]
fn missing_map_file_is_named() {
    let (_, text) = shipped("perception.toml");
    let bad = replace(&text, "yaml = \"../maps/lab.yaml\"", "yaml = \"../maps/no-such-room.yaml\"");
    let e = parse_as::<PerceptionConfig>("perception.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("map.yaml"));
    assert!(e.reason.contains("no-such-room.yaml") && e.reason.contains("does not exist"), "{e}");
    assert_eq!(e.line, Some(line_of(&bad, "no-such-room")));
}

/// Mapping mode (issue 12): a new room has no map yet, so `map.yaml` may be ignored, and only it.
#[test]
fn mapping_mode_ignores_only_the_missing_map() {
    let (_, text) = shipped("perception.toml");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("perception.toml");
    std::fs::write(&path, replace(&text, "yaml = \"../maps/lab.yaml\"", "yaml = \"no-such-room.yaml\"")).unwrap();
    assert!(config::load::<PerceptionConfig>(&path).is_err());
    let p: PerceptionConfig = config::load_ignoring(&path, &["map.yaml"]).unwrap();
    assert!(!p.map_yaml(dir.path()).exists());
    // Any other problem still counts.
    let bad = replace(&std::fs::read_to_string(&path).unwrap(), "cluster = 1", "cluster = 0");
    std::fs::write(&path, bad).unwrap();
    let e = config::load_ignoring::<PerceptionConfig>(&path, &["map.yaml"]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("lidar.cluster"), "{e}");
}

#[test]
fn toml_syntax_error_gives_line() {
    let e = parse_as::<RobotConfig>("robot.toml", "[geometry]\ntrack_m = = 1\n");
    assert_eq!(e.line, Some(2), "{e}");
}

#[test]
fn fast_configs_differ_from_the_thesis_ones_only_in_speed() {
    let base = repo_configs_dir();
    let fast = base.join("fast");
    let robot: RobotConfig = config::load(&base.join("robot.toml")).unwrap();
    let mut robot_fast: RobotConfig = config::load(&fast.join("robot.toml")).unwrap();
    assert_eq!(robot_fast.drive.motor_max_rpm, 10.0 * robot.drive.motor_max_rpm);
    robot_fast.drive.motor_max_rpm = robot.drive.motor_max_rpm;
    assert_eq!(robot_fast, robot);

    let rt: RtLoopConfig = config::load(&base.join("rt-loop.toml")).unwrap();
    let mut rt_fast: RtLoopConfig = config::load(&fast.join("rt-loop.toml")).unwrap();
    let robot_fast: RobotConfig = config::load(&fast.join("robot.toml")).unwrap();
    rt_fast.check_against_robot(&robot_fast).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    assert!(close(rt_fast.limits.v_max_mps, 10.0 * rt.limits.v_max_mps));
    assert!(close(rt_fast.limits.a_max_mps2, 10.0 * rt.limits.a_max_mps2));
    assert!(close(rt_fast.limits.omega_max_radps, 10.0 * rt.limits.omega_max_radps));
    assert!(close(rt_fast.limits.alpha_max_radps2, 10.0 * rt.limits.alpha_max_radps2));
    assert!(close(rt_fast.limits.wheel_speed_max_mps, 10.0 * rt.limits.wheel_speed_max_mps));
    assert!(close(rt_fast.run.align_rate_radps, 10.0 * rt.run.align_rate_radps));
    assert!(close(rt_fast.run.final_turn_rate_radps, 10.0 * rt.run.final_turn_rate_radps));
    rt_fast.limits = rt.limits.clone();
    rt_fast.run.align_rate_radps = rt.run.align_rate_radps;
    rt_fast.run.final_turn_rate_radps = rt.run.final_turn_rate_radps;
    rt_fast.run.hold_distance_m = rt.run.hold_distance_m;
    rt_fast.safety.pose_fix_timeout_s = rt.safety.pose_fix_timeout_s;
    assert_eq!(rt_fast, rt, "configs/fast/rt-loop.toml differs from configs/rt-loop.toml in more than speed");

    let p: PerceptionConfig = config::load(&base.join("perception.toml")).unwrap();
    let mut p_fast: PerceptionConfig = config::load(&fast.join("perception.toml")).unwrap();
    assert_eq!(p_fast.map_yaml(&fast).canonicalize().unwrap(), p.map_yaml(&base).canonicalize().unwrap());
    assert!(close(p_fast.planner.v_max_mps, 10.0 * p.planner.v_max_mps));
    assert!(close(p_fast.planner.wheel_speed_max_mps, 10.0 * p.planner.wheel_speed_max_mps));
    p_fast.planner.v_max_mps = p.planner.v_max_mps;
    p_fast.planner.a_max_mps2 = p.planner.a_max_mps2;
    p_fast.planner.omega_max_radps = p.planner.omega_max_radps;
    p_fast.planner.alpha_max_radps2 = p.planner.alpha_max_radps2;
    p_fast.planner.wheel_speed_max_mps = p.planner.wheel_speed_max_mps;
    p_fast.map = p.map.clone();
    assert_eq!(p_fast, p, "configs/fast/perception.toml differs from configs/perception.toml in more than speed");
}

#[test]
fn deadman_out_of_range_is_named_with_its_line() {
    let (_, text) = shipped("rt-loop.toml");
    let bad = replace(&text, "deadman_s = 0.3", "deadman_s = 5.0");
    let e = parse_as::<RtLoopConfig>("rt-loop.toml", &bad);
    assert_eq!(e.key.as_deref(), Some("manual.deadman_s"), "{e}");
    assert_eq!(e.line, Some(line_of(&bad, "deadman_s")));
    let rt: RtLoopConfig = config::load(&repo_configs_dir().join("fast/rt-loop.toml")).unwrap();
    assert_eq!(rt.manual.deadman_s, 0.3);
}
