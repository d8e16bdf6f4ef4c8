//! Two systems under one prefix would drive each other's robot (one rt-loop gets both
//! perceptions' fixes and paths): `robot run` refuses a prefix under which a running process
//! publishes a system's outputs, before it starts anything, and names them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

#[test]
fn run_refuses_a_prefix_a_running_system_uses() {
    let prefix = common::unique_prefix("prefix-taken");
    common::ensure_siblings();
    let configs = common::repo().join("configs/fast");
    // The first system: a real rt-loop (no motors) publishing odometry and status under the
    // prefix. (A subscriber alone, a recorder or `robot foxglove` started first, is no system:
    // foxglove_live starts its run after such a listener.)
    let rt_loop = std::path::Path::new(env!("CARGO_BIN_EXE_robot")).with_file_name("rt-loop");
    let mut first = std::process::Command::new(rt_loop)
        .args(["--prefix", &prefix, "--motor", "null", "--duration", "60", "--config-dir"])
        .arg(&configs)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let service = ServiceName::new(&format!("{prefix}/robot/odometry")).unwrap();
    let end = Instant::now() + Duration::from_secs(30);
    while !ipc::Service::does_exist(&service, Config::global_config(), MessagingPattern::PublishSubscribe).unwrap() {
        assert!(Instant::now() < end, "rt-loop never opened {service}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let odometry = shared_types::channel::open::<ipc::Service, shared_types::channels::Odometry>(&node, &prefix).unwrap();
    while odometry.dynamic_config().number_of_publishers() == 0 {
        assert!(Instant::now() < end, "rt-loop never published odometry");
        std::thread::sleep(Duration::from_millis(20));
    }

    let out = common::run_robot(&["run", "--prefix", &prefix, "--config-dir", configs.to_str().unwrap()]);
    let _ = first.kill();
    let _ = first.wait();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("prefix {prefix} is in use by another running system")), "{stderr}");
    assert!(stderr.contains(&format!("{prefix}/robot/")), "names the services: {stderr}");
    assert!(!stderr.contains("ready"), "something was started: {stderr}");
}
