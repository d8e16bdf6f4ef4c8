//! End-to-end global localisation (issue 13): the real `robot run` with the real processes at 10×
//! the thesis's limits, watched live over iceoryx2. Without an initial pose perception must find
//! the robot from its scans; a kidnapped robot must notice, stand, relocalise and arrive.
//! One run at a time: they share two cores and rt-loop's real-time core. Run each alone:
//! `cargo test -p system-tests --test e2e_global -- NAME --exact`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use shared_types::channels::status::reason;
use shared_types::RunState;
use system_tests::observe::{Observer, Seen};
use system_tests::{bin, repo, unique_prefix};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

struct Run {
    summary: serde_json::Value,
    seen: Seen,
    stderr: String,
    success: bool,
}

fn run(args: &[&str], tag: &str) -> Run {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    for name in ["sim", "perception", "rt-loop"] {
        bin(name);
    }
    let prefix = unique_prefix(tag);
    let observer = Observer::start(&prefix);
    let mut child = Command::new(bin("robot"))
        .current_dir(repo())
        .arg("run")
        .args(args)
        .args(["--config-dir", "configs/fast", "--timeout", "240", "--prefix", &prefix, "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn robot run");
    let started = Instant::now();
    while !matches!(child.try_wait(), Ok(Some(_))) {
        if started.elapsed() > Duration::from_secs(420) {
            let _ = child.kill();
            panic!("robot run {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("robot output");
    let seen = observer.finish();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let summary = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    eprintln!("{stderr}\n{summary:#}");
    Run { summary, seen, stderr, success: out.status.success() }
}

fn f(r: &Run, key: &str) -> f64 {
    r.summary[key].as_f64().unwrap_or_else(|| panic!("summary has no number `{key}`: {:#}", r.summary))
}

fn count(r: &Run, key: &str) -> u64 {
    r.summary[key].as_u64().unwrap_or_else(|| panic!("summary has no count `{key}`: {:#}", r.summary))
}

fn arrived(r: &Run) {
    assert!(r.success, "robot run failed: {}", r.stderr);
    assert_eq!(r.summary["outcome"], "done");
    assert_eq!(r.summary["success"], true);
    assert_eq!(r.summary["collisions"], 0, "collided");
}

/// The thesis run A → B with no initial pose at all: perception localises from the first scans
/// (a reset fix), plans from there, and the robot arrives within 1 cm / 1°.
#[test]
fn thesis_run_without_an_initial_pose_localises_and_arrives() {
    let r = run(&["configs/scenarios/thesis_a_to_b.toml", "--no-initial-pose"], "noinit");
    arrived(&r);
    assert!(f(&r, "final_position_error_m") <= 0.01, "final position error {} m", f(&r, "final_position_error_m"));
    assert!(f(&r, "final_heading_error_deg") <= 1.0, "final heading error {}°", f(&r, "final_heading_error_deg"));
    // The first fix may come before the launcher subscribes (it connects after rt-loop is
    // ready), so perception's own log is the witness that the pose came from the global search.
    let log = std::fs::read_to_string(std::path::Path::new(r.summary["log_dir"].as_str().unwrap()).join("perception.log")).unwrap();
    assert!(log.contains("published as a reset"), "no global fix was published:\n{log}");
    assert_eq!(count(&r, "lost"), 0, "lost on an undisturbed run");
    assert_eq!(count(&r, "faults"), 0, "rt-loop faulted: {}", r.summary["fault_reasons"]);
    assert!(r.stderr.is_empty() || !r.stderr.contains("panicked"), "{}", r.stderr);
}

/// The thesis run kidnapped mid-run (`tests/scenarios/kidnap.toml`: once the robot has driven
/// 0.3 m, 0.8 m to its side and turned 90°): perception flags LOST, rt-loop stands with neutral duties before the robot
/// has driven 0.2 m on the wrong belief (measured on the simulator's truth), perception
/// relocalises with a reset fix, the run resumes and arrives without a collision.
#[test]
fn kidnapped_robot_stands_relocalises_and_arrives() {
    let r = run(&["tests/scenarios/kidnap.toml"], "kidnap");
    let truth = &r.seen.truth;
    // The kidnap: the one truth step of more than 0.5 m.
    let jump = truth.windows(2).position(|w| w[0].pose_in_map.distance_to(&w[1].pose_in_map) > 0.5).expect("no kidnap in sim/truth");
    let kidnapped = truth[jump + 1].stamp;
    let was_driving = r.seen.status.iter().rev().find(|s| s.stamp <= kidnapped).and_then(|s| RunState::from_u8(s.run_state)).is_some_and(RunState::is_moving);
    assert!(was_driving, "the kidnap must happen while the robot drives (move `at_s` in kidnap.toml)");
    let lost = r.seen.status.iter().find(|s| s.stamp > kidnapped && s.run_state == RunState::Blocked as u8 && s.reason == reason::LOST).expect("rt-loop never stood for LOST");
    let neutral = r.seen.motor.iter().find(|m| m.stamp >= lost.stamp).expect("no duties after the stop");
    assert_eq!((neutral.duty_left, neutral.duty_right), (0.5, 0.5), "Blocked (lost) but the duties are not neutral");
    let driven: f64 = truth[jump + 1..].windows(2).take_while(|w| w[1].stamp <= neutral.stamp).map(|w| w[0].pose_in_map.distance_to(&w[1].pose_in_map)).sum();
    eprintln!("kidnapped at {:?} → {:?}", truth[jump].pose_in_map, truth[jump + 1].pose_in_map);
    eprintln!("kidnapped → neutral: {:.3} s, {driven:.3} m driven on the wrong belief", neutral.stamp.secs_since(kidnapped));
    assert!(driven < 0.2, "drove {driven:.3} m on the wrong belief before neutral");
    arrived(&r);
    assert!(count(&r, "lost") >= 1, "the summary counts no lost event");
    assert!(count(&r, "relocalisations") >= 1, "the summary counts no relocalisation");
}
