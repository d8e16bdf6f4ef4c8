//! `perception lidar-dump` against the emulator on a pty: prints the sensor info and N scans; a
//! missing device fails with a message naming the path.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod lidar_support;

use std::process::Command;

use lidar_support::with_timeout;
use sim::emulator::{Emulator, EmulatorConfig, PatternSource};

#[test]
fn dumps_info_and_scans_as_json() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.025;
        let emulator = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_perception")).args(["lidar-dump", "--device"]).arg(&link).args(["--count", "3", "--json"]).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines.len(), 5, "{stdout}");
        assert_eq!(lines[0]["serial"], "H1510998");
        assert_eq!(lines[0]["afrt"], 384);
        for scan in &lines[1..4] {
            assert_eq!(scan["beams"], 682);
            assert_eq!(scan["first_ranges_mm"].as_array().unwrap().len(), 8);
            assert!(scan["error_codes"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum::<u64>() > 0);
        }
        assert_eq!(lines[4]["counters"]["scans"], 3);
        emulator.stop().unwrap();
    });
}

#[test]
fn text_output_and_missing_device() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.025;
        let emulator = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_perception")).args(["lidar-dump", "--device"]).arg(&link).args(["--count", "2"]).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success());
        assert!(stdout.contains("URG-04LX-UG01") && stdout.matches("beams 682").count() == 2, "{stdout}");
        emulator.stop().unwrap();

        let missing = dir.path().join("nothing-here");
        let out = Command::new(env!("CARGO_BIN_EXE_perception")).args(["lidar-dump", "--device"]).arg(&missing).args(["--timeout-s", "0.5"]).output().unwrap();
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&missing.display().to_string()), "{stderr}");
    });
}

/// A missing device is reported at once (not after the scan timeout), naming the serial devices
/// that exist; `--wait` waits until it appears and then dumps it.
#[test]
fn missing_device_fails_at_once_and_wait_waits_for_it() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("ttyACM9");
        // A scan timeout far longer than the test's own: only an immediate answer passes.
        let out = Command::new(env!("CARGO_BIN_EXE_perception")).args(["lidar-dump", "--device"]).arg(&missing).args(["--timeout-s", "600"]).output().unwrap();
        assert!(!out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&format!("{}: no such device", missing.display())), "{stderr}");
        assert!(stderr.contains("serial devices present:") && stderr.contains("--wait"), "{stderr}");

        // With --wait it waits; the emulator's pty link appears later and the dump succeeds.
        let mut child = Command::new(env!("CARGO_BIN_EXE_perception"))
            .args(["lidar-dump", "--wait", "--count", "1", "--json", "--device"])
            .arg(&missing)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(500));
        assert!(child.try_wait().unwrap().is_none(), "lidar-dump --wait did not wait for the device");
        let mut config = EmulatorConfig::new(&missing);
        config.scan_period_s = 0.025;
        let emulator = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        let out = child.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.lines().any(|l| l.contains("\"beams\":682")), "{stdout}");
        emulator.stop().unwrap();
    });
}
