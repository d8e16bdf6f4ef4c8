//! Scenario files: the shipped ones load; bad ones are refused naming file, key and reason.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::path::PathBuf;

use sim::scenario::Scenario;

fn header() -> String {
    let repo = common::repo();
    format!(
        "map = \"{}\"\nrobot = \"{}\"\nstart = {{ x = 0.5, y = 1.0, theta = 0.785 }}\ngoal = {{ x = 2.0, y = 4.0, theta = 0.0 }}\n",
        repo.join("maps/lab.yaml").display(),
        repo.join("configs/robot.toml").display()
    )
}

fn error_of(text: &str) -> String {
    let path = PathBuf::from("/tmp/bad-scenario.toml");
    match Scenario::parse(&path, text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_scenarios_load() {
    let dir = common::repo().join("configs/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.world.footprint_free(s.start(), 0.0), "{}: start not free", path.display());
            n += 1;
        }
    }
    assert!(n >= 5, "expected the five scenarios of issue 4, found {n}");
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let e = error_of(&format!("{}\n[lidar]\nrange_noise = 0.01\n", header()));
    assert!(e.contains("/tmp/bad-scenario.toml:7"), "{e}");
    assert!(e.contains("range_noise"), "{e}");
}

#[test]
fn obstacle_off_the_map_is_refused() {
    let e = error_of(&format!("{}\n[[obstacles]]\nname = \"crate\"\nshape = \"box\"\nsize = [0.4, 0.4]\nat = [7.0, 1.0]\n", header()));
    assert!(e.contains("obstacles[0].at"), "{e}");
    assert!(e.contains("`crate`") && e.contains("off the map"), "{e}");
}

#[test]
fn start_inside_a_wall_is_refused() {
    // (0.8, 2.5) is inside the long table of maps/lab.
    let text = header().replace("start = { x = 0.5, y = 1.0", "start = { x = 0.8, y = 2.5");
    let e = error_of(&text);
    assert!(e.contains("key `start`") && e.contains("wall"), "{e}");
    assert!(e.contains("bad-scenario.toml:3"), "{e}");
}

#[test]
fn start_on_an_obstacle_is_refused() {
    let e = error_of(&format!("{}\n[[obstacles]]\nname = \"bin\"\nshape = \"circle\"\nradius = 0.2\nat = [0.6, 1.1]\n", header()));
    assert!(e.contains("key `start`") && e.contains("obstacle `bin`"), "{e}");
}

#[test]
fn inconsistent_obstacles_are_refused() {
    let e = error_of(&format!("{}\n[[obstacles]]\nshape = \"circle\"\nsize = [1.0, 1.0]\nat = [1.0, 1.0]\n", header()));
    assert!(e.contains("obstacles[0].shape") && e.contains("radius"), "{e}");
    let e = error_of(&format!("{}\n[[obstacles]]\nshape = \"circle\"\nradius = 0.1\nwaypoints = [[5, 1, 1], [2, 1, 2]]\n", header()));
    assert!(e.contains("obstacles[0].waypoints") && e.contains("increase"), "{e}");
    let e = error_of(&format!("{}\n[[obstacles]]\nshape = \"circle\"\nradius = 0.1\nat = [1.0, 1.0]\nappear_s = 5\ndisappear_s = 2\n", header()));
    assert!(e.contains("obstacles[0].disappear_s"), "{e}");
}

#[test]
fn missing_map_is_named() {
    let text = header().replace("maps/lab.yaml", "maps/nope.yaml");
    let e = error_of(&text);
    assert!(e.contains("key `map`") && e.contains("nope.yaml"), "{e}");
}

#[test]
fn emulator_faults_are_checked_with_their_key() {
    let e = error_of(&format!("{}\n[emulator]\nlink_path = \"/tmp/x\"\n[emulator.faults]\ncorrupt_line_fraction = 2.0\n", header()));
    assert!(e.contains("emulator.faults.corrupt_line_fraction") && e.contains("0…1"), "{e}");
    assert!(e.contains("bad-scenario.toml:9"), "{e}");
    let e = error_of(&format!("{}\n[emulator]\nlink_path = \"/tmp/x\"\nbaud = 3\n", header()));
    assert!(e.contains("baud"), "{e}");
}

#[test]
fn the_process_refuses_a_bad_scenario_with_the_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, format!("{}\n[plant]\nrate_hz = 100\n", header())).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sim")).arg("--scenario").arg(&path).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:7") && err.contains("plant.rate_hz") && err.contains("1000"), "{err}");
}

#[test]
fn a_wider_robot_override_is_checked_against_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let wide = dir.path().join("wide.toml");
    let text = std::fs::read_to_string(common::repo().join("configs/robot.toml")).unwrap().replace("width_m = 0.450", "width_m = 2.5");
    std::fs::write(&wide, text).unwrap();
    let scenario = Scenario::load(&common::repo().join("configs/scenarios/thesis_a_to_b.toml")).unwrap();
    assert!(scenario.check_poses().is_ok());
    let wide: shared_types::config::RobotConfig = shared_types::config::load(&wide).unwrap();
    let e = scenario.with_robot(wide).check_poses().unwrap_err().to_string();
    assert!(e.contains("thesis_a_to_b.toml") && e.contains("key `start`") && e.contains("2.5 m") && e.contains("wall"), "{e}");
}

#[test]
fn bad_kidnaps_are_refused_naming_the_key_and_line() {
    // Line 7 holds the bad `at_s`.
    let e = error_of(&format!("{}\n[[faults]]\nkind = \"kidnap\"\nat_s = -1.0\ndy = 0.8\n", header()));
    assert!(e.contains("faults[0].at_s") && e.contains("≥ 0"), "{e}");
    assert!(e.contains("/tmp/bad-scenario.toml:"), "{e}");
    let e = error_of(&format!("{}\n[[faults]]\nkind = \"teleport\"\nat_s = 1.0\n", header()));
    assert!(e.contains("bad-scenario.toml:7") && e.contains("teleport") && e.contains("kidnap"), "{e}");
    let e = error_of(&format!("{}\n[[faults]]\nkind = \"kidnap\"\nat_s = 1.0\ndtheta = nan\n", header()));
    assert!(e.contains("faults[0].dtheta"), "{e}");
    let e = error_of(&format!("{}\n[[faults]]\nkind = \"kidnap\"\nat_s = 1.0\nframe = \"world\"\n", header()));
    assert!(e.contains("bad-scenario.toml:9") && e.contains("world") && e.contains("robot"), "{e}");
}

#[test]
fn a_kidnap_moves_the_true_robot_at_its_time() {
    let text = format!("{}\n[[faults]]\nkind = \"kidnap\"\nat_s = 0.05\ndy = 0.8\ndtheta = 1.5707963267948966\n", header());
    let scenario = Scenario::parse(&PathBuf::from("/tmp/kidnap.toml"), &text).unwrap();
    let mut sim = sim::simulation::Simulation::new(&scenario, shared_types::Stamp::from_nanos(1_000_000_000));
    for _ in 0..40 {
        sim.step(0.001);
    }
    assert_eq!(sim.state().pose, scenario.start(), "standing still before the kidnap");
    for _ in 0..20 {
        sim.step(0.001);
    }
    let moved = sim.state().pose;
    // Start (0.5, 1.0) facing 45°: 0.8 m to its left is (0.5 − 0.566, 1.0 + 0.566).
    assert!((moved.x - (0.5 - 0.8 * std::f64::consts::FRAC_1_SQRT_2)).abs() < 1e-3, "{moved:?}");
    assert!((moved.y - (1.0 + 0.8 * std::f64::consts::FRAC_1_SQRT_2)).abs() < 1e-3, "{moved:?}");
    assert!((moved.theta - 0.785 - std::f64::consts::FRAC_PI_2).abs() < 1e-3, "{moved:?}");
}
