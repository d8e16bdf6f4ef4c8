//! `robot goal` / `robot pose` with negative coordinates, as a user types them, against the real
//! binary (with nothing running on the prefix it still sends and says so).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::process::Command;

#[test]
fn goal_and_pose_with_negative_numbers_are_sent() {
    let prefix = format!("t{}-cli-negative", std::process::id());
    for line in [["goal", "1", "-0.5", "0"], ["pose", "-14.5", "-24.5", "-1.5708"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_robot")).args(["--prefix", &prefix]).args(line).output().unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "robot {line:?}: {stderr}");
        assert!(stdout.starts_with("sent;"), "robot {line:?}: {stdout}");
    }
    // A negative timeout is parsed and then refused with a message naming the flag.
    let out = Command::new(env!("CARGO_BIN_EXE_robot")).args(["run", "--timeout", "-5"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--timeout must be > 0 s, got -5"), "{stderr}");
}
