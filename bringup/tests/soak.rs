//! `robot soak --runs 2` on the lab (issue #17 "Variety"): two real simulator runs of generated
//! scenarios through the real launcher; a line per run, a JSON summary that agrees with the
//! runs, and for a failed run its scenario (loadable, so `robot run` can repeat it) and its
//! recording kept, for a passed one nothing left behind.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{ensure_siblings, repo};

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Waits at most `limit`; past it the soak gets SIGINT (it stops its run and the children), then
/// is killed, and the test fails.
fn wait(mut child: Child, limit: Duration) -> std::process::Output {
    let end = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
            std::thread::sleep(Duration::from_secs(10));
            let _ = child.kill();
            let _ = child.wait();
            panic!("robot soak did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn two_generated_lab_runs_report_lines_a_summary_and_keep_what_failed() {
    ensure_siblings();
    let out_dir = tempfile::tempdir().unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_robot"))
        .current_dir(repo())
        .args(["soak", "--runs", "2", "--seed", "3", "--json", "--maps", "lab=maps/lab.yaml", "--config-dir", "configs/fast", "--timeout", "150"])
        .arg("--out")
        .arg(out_dir.path())
        .env_remove("CARGO")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // stdout/stderr are piped and only read at the end: the soak writes little (a line per run).
    let out = wait(child, Duration::from_secs(600));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 1)), "robot soak failed to run: {stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("no JSON on stdout ({e}): {stderr}"));
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for (i, run) in runs.iter().enumerate() {
        assert!(stderr.contains(&format!("run  {}/2 lab (", i + 1)), "no line for run {}: {stderr}", i + 1);
        let scenario = &run["scenario"];
        assert_eq!(scenario["map"], "lab");
        let (s, g) = (&scenario["start"], &scenario["goal"]);
        let d = (s[0].as_f64().unwrap() - g[0].as_f64().unwrap()).hypot(s[1].as_f64().unwrap() - g[1].as_f64().unwrap());
        assert!((1.0..=4.0).contains(&d), "start–goal distance {d}");
        let path = PathBuf::from(scenario["path"].as_str().unwrap());
        let kept: Vec<PathBuf> = run["kept"].as_array().unwrap().iter().map(|p| PathBuf::from(p.as_str().unwrap())).collect();
        if run["success"].as_bool().unwrap() {
            assert!(kept.is_empty() && !path.exists(), "a passed run leaves nothing: {kept:?}");
        } else {
            assert_eq!(kept.len(), 2, "{run}");
            sim::scenario::Scenario::load(&kept[0]).expect("a kept scenario loads");
            let recording = recording::McapFile::open(&kept[1]).expect("a kept recording opens");
            let mut scans = 0;
            recording
                .for_each_message(|m| {
                    scans += usize::from(m.topic == "robot/scan");
                    Ok(())
                })
                .unwrap();
            assert!(scans > 0, "the kept recording has the run's scans");
        }
        for c in run["collisions"].as_array().unwrap() {
            assert!(c["with"].is_string() && c["robot_fault"].is_boolean(), "{c}");
        }
    }
    let summary = &report["summary"];
    let successes = runs.iter().filter(|r| r["success"] == true).count();
    assert_eq!((summary["runs"].as_u64(), summary["successes"].as_u64()), (Some(2), Some(successes as u64)));
    assert_eq!(out.status.code(), Some(if successes == 2 { 0 } else { 1 }));
}

/// `--only K` counts runs from 1: `--only 0` is refused with the reason, before any run starts.
#[test]
fn only_zero_is_refused_with_the_reason() {
    let refused = Command::new(env!("CARGO_BIN_EXE_robot")).current_dir(repo()).args(["soak", "--only", "0"]).env_remove("CARGO").output().unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--only counts runs from 1"), "{}", String::from_utf8_lossy(&refused.stderr));
}
