//! `robot run --foxglove` seen by a client that is not ours: Foxglove's own
//! `@foxglove/ws-protocol` FoxgloveClient under node (`tests/foxglove/client.js`) connects to a
//! simulator run, subscribes, gets a 682-beam scan and a pose near the true one, and publishes a
//! goal as Foxglove's 3D panel does; the goal must arrive on `robot/command` (a real iceoryx2
//! subscriber here), and a goal outside the map must be refused.
//!
//! Needs node and `npm ci` in `tests/foxglove` (what `.ci/run` does). Under `CI=true` a missing
//! node or package fails the test; elsewhere it is skipped with a note.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::io::{BufRead, BufReader};
mod common;
use common::{ensure_siblings, repo};

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command as RobotCommand, CommandKind};

fn ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The node client's directory when node and its packages are there; `None` (skip) otherwise,
/// except under CI, where that fails.
fn node_client() -> Option<PathBuf> {
    let dir = repo().join("tests/foxglove");
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        assert!(!ci(), "CI=true but node is not installed (.ci/run installs nodejs and npm)");
        eprintln!("note: node not found; skipping the Foxglove client test (install nodejs, then `npm ci` in tests/foxglove)");
        return None;
    }
    if !dir.join("node_modules/@foxglove/ws-protocol").is_dir() {
        assert!(!ci(), "CI=true but tests/foxglove has no node_modules (.ci/run runs `npm ci` there)");
        eprintln!("note: @foxglove/ws-protocol not installed; skipping (run `npm ci` in tests/foxglove)");
        return None;
    }
    Some(dir)
}

/// Kills the child when the test ends, however it ends.
struct Reaper(Child);

impl Drop for Reaper {
    fn drop(&mut self) {
        // SIGINT first: robot run stops rt-loop (neutral duties) and the rest.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGINT) };
        let end = Instant::now() + Duration::from_secs(15);
        while Instant::now() < end {
            if self.0.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_foxglove_client_watches_the_run_and_its_goal_becomes_a_command() {
    let Some(client_dir) = node_client() else { return };
    ensure_siblings();
    let prefix = format!("test-foxglove-{}-{}", std::process::id(), shared_types::Stamp::now().nanos);

    // Subscribed before the run starts, so no command is missed.
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let commands = open::<ipc::Service, RobotCommand>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();

    let mut run = Command::new(env!("CARGO_BIN_EXE_robot"));
    run.current_dir(repo())
        .args(["run", "configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--timeout", "200", "--json"])
        .args(["--prefix", &prefix, "--foxglove=127.0.0.1:0"])
        // No nested cargo build from inside the test (ensure_siblings built them).
        .env_remove("CARGO")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut run = Reaper(run.spawn().unwrap());
    let (url_tx, url_rx) = mpsc::channel();
    let stderr = run.0.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(url) = line.split("Foxglove live on ").nth(1) {
                let _ = url_tx.send(url.trim().to_string());
            }
            eprintln!("robot run: {line}");
        }
    });
    let url = url_rx.recv_timeout(Duration::from_secs(120)).expect("robot run never said where Foxglove is served");

    let goal = (1.5, 3.0, 0.5);
    let client = Command::new("node")
        .current_dir(&client_dir)
        .args(["client.js", &url, &goal.0.to_string(), &goal.1.to_string(), &goal.2.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    // client.js gives up by itself after 60 s; this is the watchdog behind it.
    let (out_tx, out_rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = out_tx.send(client.wait_with_output());
    });
    let out = out_rx.recv_timeout(Duration::from_secs(90)).expect("node client hung").unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let seen: serde_json::Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("client output {text:?}: {e}"));
    eprintln!("client saw: {seen}");
    assert!(out.status.success(), "client failed: {seen}");

    // The server as Foxglove's app sees it.
    let caps = seen["capabilities"].as_array().unwrap();
    assert!(caps.iter().any(|c| c == "clientPublish") && caps.iter().any(|c| c == "time"), "{caps:?}");
    assert_eq!(seen["supported_encodings"], serde_json::json!(["json"]));
    assert!(seen["ros_distro"].is_string(), "no ROS_DISTRO: the 3D panel would hide its publish tool");
    assert_eq!(seen["topics"]["robot/scan"]["schemaName"], "foxglove.LaserScan");
    assert_eq!(seen["topics"]["robot/map"]["schemaName"], "foxglove.Grid");

    // The run's content: the URG-04LX's 682 measured beams, and the model pose near the truth.
    assert_eq!(seen["scan"]["ranges"], 682, "{seen}");
    assert_eq!(seen["scan"]["frame_id"], "laser");
    // Perception's first fix against the true pose at its scan's stamp, and rt-loop's model pose
    // afterwards against the truth at its own stamp.
    let near = |what: &str, truth: &serde_json::Value, limit: f64| {
        let (x, y) = (seen[what]["x"].as_f64().unwrap(), seen[what]["y"].as_f64().unwrap());
        let (tx, ty) = (truth["x"].as_f64().unwrap(), truth["y"].as_f64().unwrap());
        let off = (x - tx).hypot(y - ty);
        eprintln!("{what} ({x:.3}, {y:.3}) vs truth ({tx:.3}, {ty:.3}): {off:.3} m");
        assert!(off < limit, "{what} ({x}, {y}) is {off} m from the truth ({tx}, {ty})");
    };
    assert_eq!(seen["pose_fix"]["frame_id"], "map");
    near("pose_fix", &seen["truth_at_fix"], 0.05);
    near("odometry", &seen["odometry"]["truth"], 0.1);
    assert!(seen["map"]["column_count"].as_u64().unwrap() > 0);
    assert_eq!(seen["bad_goal_refused"], true, "{seen}");

    // The goal arrived as a command on robot/command; the refused one did not.
    let end = Instant::now() + Duration::from_secs(5);
    let mut goals = Vec::new();
    while Instant::now() < end {
        while let Some(sample) = commands.receive().unwrap() {
            let c = *sample.payload();
            if CommandKind::from_u32(c.kind) == Some(CommandKind::SetGoal) {
                goals.push(c.pose_in_map);
            }
        }
        if goals.iter().any(|p| (p.x - goal.0).abs() < 1e-9 && (p.y - goal.1).abs() < 1e-9) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let ours = goals.iter().find(|p| (p.x - goal.0).abs() < 1e-9 && (p.y - goal.1).abs() < 1e-9);
    let ours = ours.unwrap_or_else(|| panic!("the published goal never arrived on robot/command; goals seen: {goals:?}"));
    assert!((ours.theta - goal.2).abs() < 1e-9, "{ours:?}");
    assert!(goals.iter().all(|p| p.x.abs() < 1e3), "the goal outside the map was sent: {goals:?}");
    drop(run);
}
