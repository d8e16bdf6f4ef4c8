//! Two systems under one prefix would drive each other's robot (one rt-loop gets both
//! perceptions' fixes and paths): `robot run` refuses a prefix a running process already holds
//! services under, before it starts anything, and names them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

#[test]
fn run_refuses_a_prefix_a_running_system_uses() {
    let prefix = common::unique_prefix("prefix-taken");
    let dir = tempfile::tempdir().unwrap();
    // The first system: a real process (the recorder) subscribed to every channel of the prefix.
    let mut first = common::robot()
        .args(["--prefix", &prefix, "record", "-o"])
        .arg(dir.path().join("first.mcap"))
        .arg("--no-configs")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let service = ServiceName::new(&format!("{prefix}/robot/odometry")).unwrap();
    let end = Instant::now() + Duration::from_secs(30);
    while !ipc::Service::does_exist(&service, Config::global_config(), MessagingPattern::PublishSubscribe).unwrap() {
        assert!(Instant::now() < end, "the recorder never opened {service}");
        std::thread::sleep(Duration::from_millis(20));
    }

    let configs = common::repo().join("configs/fast");
    let out = common::run_robot(&["run", "--prefix", &prefix, "--config-dir", configs.to_str().unwrap()]);
    let _ = first.kill();
    let _ = first.wait();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("prefix {prefix} is in use by another running system")), "{stderr}");
    assert!(stderr.contains(&format!("{prefix}/robot/")), "names the services: {stderr}");
    assert!(!stderr.contains("ready"), "something was started: {stderr}");
}
