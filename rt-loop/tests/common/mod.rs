//! Helpers for the tests that spawn the real binary.

#![allow(dead_code)] // each test file uses a subset

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind, PathPoint, Safety, TimedPath};
use shared_types::config::repo_configs_dir;
use shared_types::{Pose2, Stamp};

pub fn spawn(prefix: &str, motor: &str, config: &Path) -> Child {
    let mut child = Process::new(env!("CARGO_BIN_EXE_rt-loop"))
        .args(["--config", config.to_str().unwrap(), "--robot", repo_configs_dir().join("robot.toml").to_str().unwrap()])
        .args(["--prefix", prefix, "--motor", motor])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if line.as_deref().map(|l| l.trim() == "rt-loop: ready").unwrap_or(false) {
                let _ = tx.send(());
            }
        }
    });
    if rx.recv_timeout(Duration::from_secs(30)).is_err() {
        let _ = child.kill();
        let out = child.wait_with_output().unwrap();
        panic!("no ready line; stderr: {}", String::from_utf8_lossy(&out.stderr));
    }
    child
}

pub fn wait_exit(child: &mut Child, timeout: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("rt-loop did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

pub fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// The operator and perception: a plan along +x, start, and heartbeats for `seconds`, calling
/// `each` every 10 ms.
pub fn drive(prefix: &str, seconds: f64, mut each: impl FnMut()) {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let command = open::<ipc::Service, Command>(&node, prefix).unwrap().publisher_builder().create().unwrap();
    let path_pub = open::<ipc::Service, TimedPath>(&node, prefix).unwrap().publisher_builder().create().unwrap();
    let safety = open::<ipc::Service, Safety>(&node, prefix).unwrap().publisher_builder().create().unwrap();
    let mut path = Box::new(TimedPath::EMPTY);
    path.plan_id = 1;
    path.len = 200;
    for i in 0..200 {
        path.points[i] = PathPoint { x: 0.01 * i as f64, y: 0.0, t: 0.5 * i as f64 };
    }
    path_pub.send_copy(*path).unwrap();
    let start = Instant::now();
    let mut k = 0;
    while start.elapsed().as_secs_f64() < seconds {
        let now = Stamp::now();
        safety.send_copy(Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, ..Default::default() }).unwrap();
        if k == 2 {
            command.send_copy(Command::new(CommandKind::Start, Pose2::default(), 1)).unwrap();
        }
        k += 1;
        for _ in 0..5 {
            std::thread::sleep(Duration::from_millis(10));
            each();
        }
    }
}

