//! Helpers for the cross-process tests in `tests/tests/`: build the real binaries of the current
//! tree, run them with a hard timeout, and read what they print.
//!
//! Test-support code: a failed set-up step is a failed test, so panicking is the right answer.
#![allow(clippy::unwrap_used, clippy::expect_used)]

pub mod observe;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Path of a workspace binary in the target directory this test was built into, after
/// building every binary of the current tree with the same cargo, profile and target directory
/// (once per test process, however many tests ask in parallel). A binary left in `target/` by an
/// older tree is never run: cargo rebuilds it if any source changed.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let dir = BUILT.get_or_init(build_binaries);
    let path = dir.join(name);
    assert!(path.is_file(), "{} missing after building the workspace's binaries", path.display());
    path
}

/// `cargo build --workspace --bins` with the test's own profile and target dir; returns
/// `target/<profile>`.
fn build_binaries() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    // target/<profile>/deps/<test> → target/<profile> and target
    let profile_dir = exe.parent().and_then(Path::parent).expect("the test runs from target/<profile>/deps").to_path_buf();
    let target_dir = profile_dir.parent().expect("target/<profile> has a parent").to_path_buf();
    let profile = profile_dir.file_name().and_then(|n| n.to_str()).expect("a UTF-8 profile directory").to_string();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build.current_dir(repo()).args(["build", "--workspace", "--bins", "--target-dir"]).arg(&target_dir);
    // The dev profile's directory is `debug`; every other profile's is its own name.
    if profile != "debug" {
        build.args(["--profile", &profile]);
    }
    let started = Instant::now();
    let status = build.status().expect("cannot run cargo to build the binaries");
    assert!(status.success(), "building the workspace's binaries failed ({status})");
    eprintln!("system-tests: binaries of the current tree built in {:.1} s ({profile})", started.elapsed().as_secs_f64());
    profile_dir
}

/// Runs `command` to completion or kills it after `timeout`; panics on timeout (a hang).
pub fn run_with_timeout(mut command: Command, timeout: Duration) -> Output {
    command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = command.spawn().unwrap_or_else(|e| panic!("cannot spawn {command:?}: {e}"));
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output();
            let stderr = out.map(|o| String::from_utf8_lossy(&o.stderr).into_owned()).unwrap_or_default();
            panic!("{command:?} did not finish within {:.0} s; stderr:\n{stderr}", timeout.as_secs_f64());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap_or_else(|e| panic!("{command:?}: {e}"))
}

/// A run prefix no other test or process uses.
pub fn unique_prefix(tag: &str) -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("t{}-{tag}-{nanos}", std::process::id())
}

/// `robot run ARGS --json` from the repo root with a hard timeout (the process binaries built
/// first, so the launcher finds them): its output and its JSON summary (`Null` when it printed
/// none).
pub fn robot_run(args: &[&str], timeout: std::time::Duration) -> (std::process::Output, serde_json::Value) {
    let mut command = std::process::Command::new(bin("robot"));
    command.current_dir(repo()).arg("run").args(args).arg("--json");
    for name in ["sim", "perception", "rt-loop"] {
        bin(name);
    }
    let out = run_with_timeout(command, timeout);
    let summary = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out, summary)
}

/// The number `key` of a run summary; fails the test, showing the summary, when there is none.
pub fn summary_f64(summary: &serde_json::Value, key: &str) -> f64 {
    summary[key].as_f64().unwrap_or_else(|| panic!("summary has no number `{key}`: {summary:#}"))
}
