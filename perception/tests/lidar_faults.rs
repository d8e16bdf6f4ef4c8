//! Each injected fault recovers with the right counter incremented and the next good scan
//! delivered, exactly as served (driver ↔ emulator over a real pty).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod lidar_support;

use std::time::{Duration, Instant};

use lidar_support::{check_pattern, lidar_config, with_timeout};
use perception::lidar::{LidarDriver, LidarError, LidarState};
use shared_types::Stamp;
use sim::emulator::{Emulator, EmulatorConfig, FaultConfig, Model, PatternSource, TimedFault};

fn emulator(link: &std::path::Path, faults: FaultConfig) -> sim::emulator::EmulatorHandle {
    let mut config = EmulatorConfig::new(link);
    config.scan_period_s = 0.025;
    config.faults = faults;
    Emulator::start(config, Box::new(PatternSource::new())).unwrap()
}

/// Polls `n` scans, checking each is exactly as served; returns their indices.
fn scans(driver: &mut LidarDriver, n: usize) -> Vec<u64> {
    (0..n)
        .map(|_| {
            match driver.poll(Duration::from_secs(5)).map(check_pattern) {
                Some(k) => k,
                None => panic!("no scan: {:?} {:?}", driver.last_error(), driver.counters()),
            }
        })
        .collect()
}

#[test]
fn corrupt_lines_drop_only_their_scan() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig { corrupt_line_fraction: 0.01, scan_lines_only: true, seed: 7, ..FaultConfig::default() });
        let mut driver = LidarDriver::new(lidar_config(&link));
        let got = scans(&mut driver, 100);
        let (c, e) = (driver.counters(), emu.counters());
        println!("emulator {e:?}\ndriver {c:?}");
        assert!(e.lines_corrupted >= 5, "faults were injected");
        assert!(c.checksum_errors + c.malformed + c.garbage_lines > 0);
        assert!(c.checksum_errors >= 1, "a corrupt data line is a checksum error");
        // Every missing index is a scan the driver dropped, never a wrong one delivered.
        let missing = (got[got.len() - 1] - got[0] + 1) - got.len() as u64;
        assert!(missing >= 1 && missing <= c.checksum_errors + c.malformed, "missing {missing}");
        assert_eq!(c.connects, 1, "the stream survived");
        emu.stop().unwrap();
    });
}

#[test]
fn corrupt_lines_everywhere_including_the_handshake() {
    with_timeout(90, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig { corrupt_line_fraction: 0.02, seed: 3, ..FaultConfig::default() });
        let mut driver = LidarDriver::new(lidar_config(&link));
        scans(&mut driver, 30);
        println!("driver {:?}", driver.counters());
        assert!(emu.counters().lines_corrupted > 0);
        emu.stop().unwrap();
    });
}

#[test]
fn dropped_lines_drop_only_their_scan() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig { drop_line_fraction: 0.01, scan_lines_only: true, seed: 11, ..FaultConfig::default() });
        let mut driver = LidarDriver::new(lidar_config(&link));
        let got = scans(&mut driver, 100);
        let (c, e) = (driver.counters(), emu.counters());
        println!("emulator {e:?}\ndriver {c:?}");
        assert!(e.lines_dropped >= 5);
        assert!(c.malformed >= 1, "a reply with a lost line is malformed");
        let missing = (got[got.len() - 1] - got[0] + 1) - got.len() as u64;
        assert!(missing >= 1);
        assert_eq!(c.connects, 1);
        emu.stop().unwrap();
    });
}

#[test]
fn stall_restarts_streaming() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig { stall: Some(TimedFault { after_scans: 20, duration_s: 0.8 }), ..FaultConfig::default() });
        let mut driver = LidarDriver::new(lidar_config(&link));
        let before = scans(&mut driver, 20);
        let after = scans(&mut driver, 20);
        let c = driver.counters();
        println!("driver {c:?}");
        assert_eq!(emu.counters().stalls, 1);
        assert!(c.stall_restarts >= 1, "no data for 3 periods restarts the stream");
        assert!(after[0] > before[19]);
        assert_eq!(c.connects, 1, "recovered without reconnecting");
        emu.stop().unwrap();
    });
}

#[test]
fn unplug_and_replug_reconnects() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig { unplug: Some(TimedFault { after_scans: 20, duration_s: 1.0 }), ..FaultConfig::default() });
        let mut driver = LidarDriver::new(lidar_config(&link));
        scans(&mut driver, 20);
        // The next scan comes from the replugged device.
        let t0 = Instant::now();
        let scan = loop {
            if let Some(scan) = driver.poll(Duration::from_secs(5)).cloned() {
                if driver.counters().connects == 2 {
                    break scan;
                }
            }
            assert!(t0.elapsed() < Duration::from_secs(20), "never recovered: {:?}", driver.last_error());
        };
        check_pattern(&scan);
        let (c, e) = (driver.counters(), emu.counters());
        println!("emulator {e:?}\ndriver {c:?}");
        assert_eq!((e.unplugs, e.replugs), (1, 1));
        assert!(c.device_lost >= 1, "EIO/BrokenPipe counted as device gone");
        assert!(c.connect_failures >= 1, "the missing link (ENOENT) was retried");
        let recovery_s = scan.received_stamp.secs_since(e.replugged_at);
        println!("first scan {recovery_s:.3} s after the device reappeared");
        assert!(recovery_s > 0.0 && recovery_s < 5.0, "recovers within 5 s of replug: {recovery_s}");
        assert_eq!(driver.state(), LidarState::Streaming);
        emu.stop().unwrap();
    });
}

#[test]
fn runtime_unplug_from_the_handle() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let emu = emulator(&link, FaultConfig::default());
        let mut driver = LidarDriver::new(lidar_config(&link));
        scans(&mut driver, 5);
        emu.unplug_for(Duration::from_millis(300));
        let t0 = Instant::now();
        while driver.counters().connects < 2 {
            driver.poll(Duration::from_millis(200));
            assert!(t0.elapsed() < Duration::from_secs(20));
        }
        scans(&mut driver, 5);
        assert!(driver.counters().device_lost >= 1);
        emu.stop().unwrap();
    });
}

#[test]
fn not_a_urg_is_a_clear_error_naming_the_path_and_retried() {
    with_timeout(30, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("modem");
        let mut config = EmulatorConfig::new(&link);
        config.model = Model::NotUrg;
        let emu = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        let mut driver = LidarDriver::new(lidar_config(&link));
        let t0 = Stamp::now();
        while Stamp::now().secs_since(t0) < 2.0 {
            assert!(driver.poll(Duration::from_millis(200)).is_none());
        }
        let err = driver.last_error().expect("an error");
        assert!(matches!(err, LidarError::NotUrg { .. }), "{err}");
        let text = err.to_string();
        assert!(text.contains(&link.display().to_string()) && text.contains("not a Hokuyo URG"), "{text}");
        assert!(driver.counters().not_urg >= 2, "retried: {:?}", driver.counters());
        emu.stop().unwrap();
    });
}

#[test]
fn missing_device_is_retried_until_it_appears() {
    with_timeout(30, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("later");
        let mut driver = LidarDriver::new(lidar_config(&link));
        assert!(driver.poll(Duration::from_millis(500)).is_none());
        let err = driver.last_error().expect("an error").to_string();
        assert!(err.contains(&link.display().to_string()), "{err}");
        let failures = driver.counters().connect_failures;
        assert!(failures >= 2, "retried with backoff");
        let emu = emulator(&link, FaultConfig::default());
        let scan = driver.poll(Duration::from_secs(5)).expect("scan once the device exists");
        check_pattern(scan);
        emu.stop().unwrap();
    });
}
