//! Helpers for the cross-process tests in `tests/tests/`: find (or build) the real binaries, run
//! them with a hard timeout, and read what they print.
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

/// Path of a workspace binary in the target directory this test was built into; builds the
/// package with the cargo running the tests when the binary is not there yet.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let dir = exe.parent().and_then(Path::parent).map(Path::to_path_buf).unwrap_or_default();
    let path = dir.join(name);
    if !path.is_file() {
        let package = match name {
            "robot" => "bringup",
            other => other,
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut build = Command::new(cargo);
        build.current_dir(repo()).args(["build", "-p", package]);
        if release {
            build.arg("--release");
        }
        let status = build.status();
        assert!(status.is_ok_and(|s| s.success()), "cannot build {package}");
    }
    assert!(path.is_file(), "{} missing", path.display());
    path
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
