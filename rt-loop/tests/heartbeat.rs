//! The real binary loses perception: heartbeats stop while it drives, and it goes to Fault with
//! neutral duties on `sim/motor` (thesis §8 `tooClose`/stop semantics, design.md safety).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

mod common;

use std::time::{Duration, Instant};

use common::{drive, signal, spawn, wait_exit};
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::status::reason;
use shared_types::channels::{MotorDuties, Status};
use shared_types::config::repo_configs_dir;
use shared_types::RunState;

#[test]
fn heartbeat_loss_while_driving_faults_to_neutral() {
    let prefix = format!("rt_heartbeat_{}", std::process::id());
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let motor = open::<ipc::Service, MotorDuties>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let status = open::<ipc::Service, Status>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let mut child = spawn(&prefix, "sim", &repo_configs_dir().join("rt-loop.toml"));
    let mut driven = false;
    drive(&prefix, 1.0, || {
        while let Some(s) = motor.receive().unwrap() {
            driven |= s.duty_left != 0.5;
        }
    });
    assert!(driven, "the loop never drove");
    // Heartbeats have stopped. Wait (bounded) for a status in Fault, then check the duties.
    let start = Instant::now();
    let mut fault = None;
    while fault.is_none() && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
        while let Some(s) = status.receive().unwrap() {
            if RunState::from_u8(s.run_state) == Some(RunState::Fault) {
                fault = Some(*s);
            }
        }
    }
    let fault = fault.expect("no Fault status after the heartbeat stopped");
    assert_eq!(fault.reason, reason::HEARTBEAT_LOST);
    assert_eq!((fault.duty_left, fault.duty_right), (0.5, 0.5));
    std::thread::sleep(Duration::from_millis(50));
    let mut last = None;
    while let Some(s) = motor.receive().unwrap() {
        last = Some(*s);
    }
    let last = last.unwrap();
    assert_eq!((last.duty_left, last.duty_right), (0.5, 0.5), "{last:?}");
    signal(&child, libc::SIGTERM);
    assert_eq!(wait_exit(&mut child, Duration::from_secs(10)).code(), Some(0));
}
