//! `perception run`'s command line against the real binary: `--map` overrides perception.toml's
//! map (`robot run` passes its scenario's), and the config directory follows the one rule.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::Path;
use std::process::Command;

use shared_types::config::CONFIG_DIR_ENV;

#[test]
fn map_flag_overrides_the_configs_map() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("scenario-map.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_perception")).args(["run", "--config-dir"]).arg(&configs).arg("--map").arg(&missing).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    // It tried the given map, not perception.toml's lab map.
    assert!(stderr.contains(&missing.display().to_string()), "{stderr}");
    assert!(!stderr.contains("lab.yaml"), "{stderr}");
}

#[test]
fn without_a_config_directory_the_error_names_every_place_looked_at() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_perception")).arg("run").current_dir(dir.path()).env_remove(CONFIG_DIR_ENV).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    if Path::new("/etc/robot").is_dir() {
        // An installed robot: the rule found /etc/robot, and the error is about its files.
        assert!(stderr.contains("/etc/robot"), "{stderr}");
        return;
    }
    assert!(stderr.contains("no configuration directory"), "{stderr}");
    assert!(stderr.contains("ROBOT_CONFIG_DIR not set") && stderr.contains("./configs (") && stderr.contains("/etc/robot is not a directory"), "{stderr}");
    // The variable is honoured, and a wrong one is an error naming it.
    let out = Command::new(env!("CARGO_BIN_EXE_perception")).arg("run").current_dir(dir.path()).env(CONFIG_DIR_ENV, dir.path().join("nope")).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("$ROBOT_CONFIG_DIR=") && stderr.contains("nope is not a directory"), "{stderr}");
}
