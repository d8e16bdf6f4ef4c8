//! The real binary, spawned: it prints its ready line, drives when told to, and on SIGTERM or
//! SIGINT writes neutral duties and exits 0 (design.md: rt-loop owns the motors). Every wait has
//! a timeout, so a hung binary fails the test instead of hanging it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

mod common;

use std::process::Command as Process;
use std::time::Duration;

use common::{drive, signal, spawn, wait_exit};
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::MotorDuties;
use shared_types::config::repo_configs_dir;

#[test]
fn sigterm_writes_neutral_on_sim_motor_then_exits_0() {
    let prefix = format!("rt_sigterm_{}", std::process::id());
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let motor = open::<ipc::Service, MotorDuties>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let mut child = spawn(&prefix, "sim", &repo_configs_dir().join("rt-loop.toml"));
    let (mut last, mut driven) = (None, false);
    let take = |last: &mut Option<MotorDuties>, driven: &mut bool| {
        while let Some(s) = motor.receive().unwrap() {
            *driven |= s.duty_left != 0.5 || s.duty_right != 0.5;
            *last = Some(*s);
        }
    };
    drive(&prefix, 1.5, || take(&mut last, &mut driven));
    assert!(driven, "the loop never drove: {last:?}");
    signal(&child, libc::SIGTERM);
    let status = wait_exit(&mut child, Duration::from_secs(10));
    take(&mut last, &mut driven);
    assert_eq!(status.code(), Some(0), "{status:?}");
    let last = last.unwrap();
    assert_eq!((last.duty_left, last.duty_right), (0.5, 0.5), "the last duties were not neutral");
}

#[test]
fn sigint_with_pwm_sysfs_leaves_neutral_and_disabled() {
    let root = tempfile::tempdir().unwrap();
    let chip = root.path().join("pwmchip0");
    for ch in ["pwm0", "pwm1"] {
        std::fs::create_dir_all(chip.join(ch)).unwrap();
        for a in ["period", "duty_cycle", "polarity", "enable"] {
            std::fs::write(chip.join(ch).join(a), "").unwrap();
        }
    }
    let text = std::fs::read_to_string(repo_configs_dir().join("rt-loop.toml")).unwrap();
    let text = text.replace("sysfs_root = \"/sys/class/pwm\"", &format!("sysfs_root = \"{}\"", root.path().display()));
    let config = root.path().join("rt-loop.toml");
    std::fs::write(&config, text).unwrap();
    let prefix = format!("rt_sigint_{}", std::process::id());
    let mut child = spawn(&prefix, "pwm-sysfs", &config);
    drive(&prefix, 1.5, || {});
    let duty = std::fs::read_to_string(chip.join("pwm0/duty_cycle")).unwrap();
    assert!(duty.lines().any(|l| l != "0" && l != "25000"), "the loop never drove: {duty:?}");
    signal(&child, libc::SIGINT);
    let status = wait_exit(&mut child, Duration::from_secs(10));
    assert_eq!(status.code(), Some(0), "{status:?}");
    for ch in ["pwm0", "pwm1"] {
        let duty = std::fs::read_to_string(chip.join(ch).join("duty_cycle")).unwrap();
        let enable = std::fs::read_to_string(chip.join(ch).join("enable")).unwrap();
        assert_eq!(duty.lines().last(), Some("25000"), "{ch}: {duty:?}");
        assert_eq!(enable, "0\n1\n0\n", "{ch}");
    }
}

#[test]
fn bad_config_exits_1_naming_the_file() {
    let out = Process::new(env!("CARGO_BIN_EXE_rt-loop"))
        .args(["--config", "/nonexistent/rt-loop.toml", "--motor", "null"])
        // The robot config comes from `./configs` of the repository by the config directory rule.
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("/nonexistent/rt-loop.toml") && stderr.contains("cannot read"), "{stderr}");
}

#[test]
fn duration_ends_the_run_and_writes_the_timing_summary() {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("out.json");
    let out = Process::new(env!("CARGO_BIN_EXE_rt-loop"))
        .args(["--config", repo_configs_dir().join("rt-loop.toml").to_str().unwrap()])
        .args(["--robot", repo_configs_dir().join("robot.toml").to_str().unwrap()])
        .args(["--prefix", &format!("rt_duration_{}", std::process::id()), "--motor", "null", "--duration", "0.3"])
        .args(["--timing-summary", summary.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("rt-loop: ready"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    for key in ["cycles", "overruns", "wake_p50_us", "wake_p99_us", "wake_p999_us", "wake_max_us", "compute_p50_us", "compute_p99_us", "compute_max_us"] {
        assert!(json[key].is_number(), "{key} missing in {json}");
    }
    let cycles = json["cycles"].as_u64().unwrap();
    assert!(cycles > 0 && cycles + json["overruns"].as_u64().unwrap() <= 300, "{json}");
}

/// rt-loop for 0.1 s on `config` with the null motor and `extra` flags, on a prefix of its own.
fn run_briefly(config: &std::path::Path, prefix: &str, extra: &[&str]) -> std::process::Output {
    Process::new(env!("CARGO_BIN_EXE_rt-loop"))
        .args(["--config", config.to_str().unwrap(), "--robot", repo_configs_dir().join("robot.toml").to_str().unwrap()])
        .args(["--prefix", &format!("{prefix}_{}", std::process::id()), "--motor", "null", "--duration", "0.1"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn require_rt_refuses_what_best_effort_warns_about() {
    // A core that does not exist (1023 is the largest the config accepts): pinning fails whatever
    // the privileges.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo_configs_dir().join("rt-loop.toml")).unwrap().replace("core = 1", "core = 1023");
    let config = dir.path().join("rt-loop.toml");
    std::fs::write(&config, text).unwrap();
    let run = |extra: &[&str]| run_briefly(&config, "rt_require", extra);
    let strict = run(&["--require-rt"]);
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(strict.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("real-time setup: pin core") && stderr.contains("1023"), "{stderr}");
    let lenient = run(&[]);
    let stderr = String::from_utf8_lossy(&lenient.stderr);
    assert_eq!(lenient.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("pin core") && stderr.contains("best-effort"), "{stderr}");
}

#[test]
fn require_rt_refuses_a_relay_that_cannot_be_pinned() {
    // The cycle's core exists; the relay's (1023) does not: best effort warns and runs the relay
    // unpinned, `--require-rt` must refuse to start (issue #17).
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo_configs_dir().join("rt-loop.toml")).unwrap().replace("relay_core = 0 ", "relay_core = 1023 ");
    assert!(text.contains("relay_core = 1023 "), "fixture: no relay_core line");
    let config = dir.path().join("rt-loop.toml");
    std::fs::write(&config, text).unwrap();
    let run = |extra: &[&str]| run_briefly(&config, "rt_require_relay", extra);
    let strict = run(&["--require-rt"]);
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(strict.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("relay thread: real-time setup: pin core") && stderr.contains("1023"), "{stderr}");
    assert!(!stderr.contains("rt-loop: ready") && !String::from_utf8_lossy(&strict.stdout).contains("rt-loop: ready"), "{stderr}");
    let lenient = run(&[]);
    let stderr = String::from_utf8_lossy(&lenient.stderr);
    assert_eq!(lenient.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("relay thread") && stderr.contains("1023") && stderr.contains("runs unpinned"), "{stderr}");
}

#[test]
fn require_rt_refuses_a_backup_relay_that_cannot_be_pinned() {
    // The backup relay (issue #17) on a core that does not exist: best effort warns and runs it
    // unpinned, `--require-rt` refuses to start, as for the main relay.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo_configs_dir().join("rt-loop.toml")).unwrap();
    let key = |l: &str| l.trim_start_matches(['#', ' ']).starts_with("backup_relay_core");
    assert!(text.lines().any(key), "fixture: no backup_relay_core line");
    let text: String = text.lines().map(|l| if key(l) { "backup_relay_core = 1023\n".to_string() } else { format!("{l}\n") }).collect();
    let config = dir.path().join("rt-loop.toml");
    std::fs::write(&config, text).unwrap();
    let run = |extra: &[&str]| run_briefly(&config, "rt_require_backup", extra);
    let strict = run(&["--require-rt"]);
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(strict.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("backup relay thread: real-time setup: pin core") && stderr.contains("1023"), "{stderr}");
    assert!(!String::from_utf8_lossy(&strict.stdout).contains("rt-loop: ready"), "{stderr}");
    let lenient = run(&[]);
    let stderr = String::from_utf8_lossy(&lenient.stderr);
    assert_eq!(lenient.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("backup relay thread") && stderr.contains("1023") && stderr.contains("runs unpinned"), "{stderr}");
}
