//! `robot foxglove` and `robot run --foxglove` refuse a non-loopback address before anything
//! starts (the SDK's server cannot check a token), and say why and what to do instead.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

mod common;

#[test]
fn a_non_loopback_listen_address_is_refused_naming_it() {
    let out = common::run_robot(&["foxglove", "--listen", "0.0.0.0:8765"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("refusing to listen on 0.0.0.0:8765") && stderr.contains("ssh -L 8765:127.0.0.1:8765"), "{stderr}");
}

#[test]
fn run_refuses_a_non_loopback_foxglove_address_before_starting_anything() {
    let prefix = common::unique_prefix("fox-run-refused");
    let out = common::run_robot(&["run", "--prefix", &prefix, "--foxglove=10.1.2.3:8765"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("refusing to listen on 10.1.2.3:8765"), "{stderr}");
    assert!(!stderr.contains("ready"), "something was started: {stderr}");
}

#[test]
fn a_bad_map_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("broken.yaml");
    std::fs::write(&yaml, "image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n").unwrap();
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/fast");
    let out = common::run_robot(&["foxglove", "--listen", "127.0.0.1:0", "--config-dir", configs.to_str().unwrap(), "--map", yaml.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("broken.yaml") || stderr.contains("nowhere.pgm"), "{stderr}");
}
