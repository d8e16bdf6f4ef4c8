//! A global (reset) fix is one message: an rt-loop that subscribes after it never gets it. The
//! launcher starts perception before rt-loop, so perception must not localise globally until
//! rt-loop is heard (its `robot/odometry`), or the reset goes into the void and rt-loop drives its
//! model from (0, 0, 0) (issue 13 / 18: a LOST right after the first global fix in 2 of 5 depot
//! runs). The real simulator and the real `perception run` with no initial pose; the test stands
//! in for rt-loop by publishing odometry.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Odometry, PoseFix, Truth};
use shared_types::{Pose2, Stamp};
use system_tests::{bin, repo, unique_prefix};

/// Children killed when the test ends, however it ends.
struct Kill(Vec<Child>);

impl Drop for Kill {
    fn drop(&mut self) {
        for c in &mut self.0 {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        }
        for c in &mut self.0 {
            let deadline = Instant::now() + Duration::from_secs(5);
            while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The first stdout line of `child` that starts with `prefix`, within `secs`.
fn ready_line(child: &mut Child, prefix: &'static str, secs: u64) -> String {
    let out = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if line.starts_with(prefix) {
                let _ = tx.send(line);
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(secs)).unwrap_or_else(|_| panic!("no `{prefix}` line within {secs} s"))
}

#[test]
fn a_reset_fix_is_published_only_once_rt_loop_is_heard() {
    let root = repo();
    let (sim_bin, perception_bin) = (bin("sim"), bin("perception"));
    let prefix = unique_prefix("waitrt");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("perception.log");
    let mut children = Kill(Vec::new());

    let mut sim = Command::new(&sim_bin)
        .current_dir(&root)
        .args(["--scenario", "configs/scenarios/thesis_a_to_b.toml", "--robot", "configs/fast/robot.toml", "--prefix", &prefix, "--lidar-link"])
        .arg(dir.path().join("lidar"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.path().join("sim.log")).unwrap())
        .spawn()
        .unwrap();
    let line = ready_line(&mut sim, "sim: ready", 30);
    children.0.push(sim);
    let lidar = line.split_whitespace().find_map(|w| w.strip_prefix("lidar=")).expect("sim names its lidar").to_string();

    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let fixes = open::<ipc::Service, PoseFix>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let truth = open::<ipc::Service, Truth>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let odometry = open::<ipc::Service, Odometry>(&node, &prefix).unwrap().publisher_builder().create().unwrap();

    // No `robot pose`: perception must find the pose itself, from the whole map.
    let mut perception = Command::new(&perception_bin)
        .current_dir(&root)
        .args(["run", "--config", "configs/fast/perception.toml", "--robot", "configs/fast/robot.toml", "--map", "maps/lab.yaml", "--prefix", &prefix, "--device", &lidar])
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    ready_line(&mut perception, "perception: ready", 30);
    children.0.push(perception);

    // Scans flow, rt-loop is silent: 3 s (the lab search takes well under a second) and no fix.
    let quiet_until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < quiet_until {
        if let Some(f) = fixes.receive().unwrap() {
            panic!("a fix was published with no rt-loop to take it: {:?}", *f.payload());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("global localisation waits for rt-loop"), "perception did not say why it waits:\n{text}");

    // rt-loop "starts": odometry every 5 ms, from its own (0, 0, 0). The reset fix must follow.
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut seq = 0;
    let reset = loop {
        assert!(Instant::now() < deadline, "no reset fix within 20 s of rt-loop's odometry:\n{}", std::fs::read_to_string(&log).unwrap());
        seq += 1;
        let o = Odometry { stamp: Stamp::now(), pose_in_map: Pose2::default(), seq, ..Odometry::default() };
        odometry.send_copy(o).unwrap();
        if let Some(f) = fixes.receive().unwrap() {
            let f = *f.payload();
            if f.reset {
                break f;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    // It is the robot's place (the laser sits a few centimetres ahead of base).
    let mut last_truth = None;
    while let Some(t) = truth.receive().unwrap() {
        last_truth = Some(t.payload().pose_in_map);
    }
    let at = last_truth.expect("the simulator publishes its truth");
    let off = reset.pose_in_map.distance_to(&at);
    assert!(off < 0.25, "reset fix {:?} is {off:.3} m from the true pose {at:?}", reset.pose_in_map);
}
