//! `robot map build` as a user runs it (issue 12): the real binary on a real recording
//! (`tests/data/thesis-fast-perception-9s.mcap`, 9 s of a simulated run) and on a CARMEN log
//! written here; every output file, `--json`, and bad input (truncated or garbled log, a log
//! without laser lines, an MCAP without scans, an unwritable DIR, a bad flag) gives a clear
//! error or warning naming the file, never a panic and never a half-written map.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data").join(name)
}

fn build(args: &[&std::ffi::OsStr]) -> (Output, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_robot")).arg("map").arg("build").args(args).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out, stdout, stderr)
}

/// FLASER lines (odometry pose included) of a robot driving 1 m along x in a 4 m × 3 m box.
fn box_log() -> String {
    let mut text = String::from("# a box room\n");
    for k in 0..40 {
        let (px, py) = (1.0 + 0.025 * k as f64, 1.5);
        let ranges: Vec<String> = (0..181)
            .map(|i| {
                let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / 180.0;
                let (dx, dy) = (a.cos(), a.sin());
                let mut best = f64::INFINITY;
                for (t, ok) in [((0.0 - px) / dx, dx < 0.0), ((4.0 - px) / dx, dx > 0.0), ((0.0 - py) / dy, dy < 0.0), ((3.0 - py) / dy, dy > 0.0)] {
                    if ok && t > 0.0 {
                        best = best.min(t);
                    }
                }
                format!("{best:.3}")
            })
            .collect();
        let t = 100.0 + 0.1 * k as f64;
        text += &format!("FLASER 181 {} {px} {py} 0 {px} {py} 0 {t:.3} host {t:.3}\n", ranges.join(" "));
    }
    text
}

#[test]
fn a_recording_builds_every_output_and_json_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("room");
    let (out, stdout, stderr) = build(&[data("thesis-fast-perception-9s.mcap").as_os_str(), "-o".as_ref(), out_dir.as_os_str(), "--resolution".as_ref(), "0.02".as_ref(), "--json".as_ref()]);
    assert!(out.status.success(), "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let scans = report["scans"].as_u64().unwrap();
    assert!(scans >= 80, "the recording's scans after the initial pose: {report}");
    for name in ["map.yaml", "map.pgm", "trajectory.txt", "map.png", "report.json"] {
        assert!(out_dir.join(name).is_file(), "{name} missing");
    }
    // The map loads in our own loader; one trajectory line per scan, stamped with the scan
    // stamps in seconds (the recording's CLOCK_MONOTONIC, increasing).
    let (_, grid) = shared_types::map::load_map(&out_dir.join("map.yaml")).unwrap();
    assert!((grid.resolution - 0.02).abs() < 1e-12);
    let lines: Vec<Vec<f64>> = std::fs::read_to_string(out_dir.join("trajectory.txt")).unwrap().lines().map(|l| l.split_whitespace().map(|f| f.parse().unwrap()).collect()).collect();
    assert_eq!(lines.len() as u64, scans);
    assert!(lines.windows(2).all(|w| w[1][0] > w[0][0]), "stamps increase");
    // The first pose is the operator's initial pose of that run (0.5, 1.0, π/4).
    assert!((lines[0][1] - 0.5).abs() < 0.05 && (lines[0][2] - 1.0).abs() < 0.05 && (lines[0][3] - 0.785).abs() < 0.05, "{:?}", lines[0]);
    // No temporary folder is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&out_dir).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n.to_string_lossy().starts_with('.')).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_carmen_log_with_garbled_lines_builds_and_names_them() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("box.clf");
    let mut text = box_log();
    text.insert_str(text.find('\n').unwrap() + 1, "FLASER 3 1.0 oops\n");
    std::fs::write(&log, text).unwrap();
    let out_dir = dir.path().join("box");
    let (out, stdout, stderr) = build(&[log.as_os_str(), "-o".as_ref(), out_dir.as_os_str()]);
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("40 scans") && stdout.contains("1 bad lines"), "{stdout}");
    assert!(stderr.contains("box.clf:2"), "the skipped line is named: {stderr}");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["bad_lines"][0]["line"], 2, "{report}");
}

#[test]
fn bad_input_is_a_clear_error_and_writes_no_map() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    // A recording without scans.
    let (out, _, stderr) = build(&[data("rt-loop-null-5s.mcap").as_os_str(), "-o".as_ref(), out_dir.as_os_str()]);
    assert!(!out.status.success());
    assert!(stderr.contains("rt-loop-null-5s.mcap") && stderr.contains("robot/scan"), "{stderr}");
    assert!(!out_dir.join("map.yaml").exists());
    // A log without laser lines.
    let log = dir.path().join("odom-only.log");
    std::fs::write(&log, "ODOM 0 0 0 0 0 0 1.0 host 1.0\nODOM 0.1 0 0 0 0 0 1.1 host 1.1\n").unwrap();
    let (out, _, stderr) = build(&[log.as_os_str(), "-o".as_ref(), out_dir.as_os_str()]);
    assert!(!out.status.success());
    assert!(stderr.contains("odom-only.log") && stderr.contains("no laser scans"), "{stderr}");
    assert!(!out_dir.join("map.yaml").exists());
    // A missing file, an unwritable DIR, a bad resolution.
    let (out, _, stderr) = build(&[dir.path().join("nope.clf").as_os_str(), "-o".as_ref(), out_dir.as_os_str()]);
    assert!(!out.status.success() && stderr.contains("nope.clf"), "{stderr}");
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, "").unwrap();
    let (out, _, stderr) = build(&[data("thesis-fast-perception-9s.mcap").as_os_str(), "-o".as_ref(), blocker.join("sub").as_os_str()]);
    assert!(!out.status.success() && stderr.contains("a-file/sub"), "{stderr}");
    let (out, _, stderr) = build(&[log.as_os_str(), "-o".as_ref(), out_dir.as_os_str(), "--resolution".as_ref(), "0".as_ref()]);
    assert!(!out.status.success() && stderr.contains("--resolution"), "{stderr}");
}
