//! Driver ↔ emulator over a real pty: handshake, 100 streamed scans with exactly the ranges
//! served (also from SCIP 1.1, and from a sensor stuck in time-adjust mode), and the host stamps.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod lidar_support;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use lidar_support::{check_pattern, lidar_config, with_timeout, Recording};
use perception::lidar::{LidarDriver, LidarState};
use sim::emulator::{Emulator, EmulatorConfig, Model, PatternSource};

fn stream_100(start_in_scip11: bool) {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("lidar");
    let mut config = EmulatorConfig::new(&link);
    config.start_in_scip11 = start_in_scip11;
    config.model = if start_in_scip11 { Model::Urg04lx } else { Model::Urg04lxUg01 };
    config.scan_period_s = 0.025;
    config.clock_start_ms = 16_776_000; // wraps 1.2 s in
    let starts = Arc::new(Mutex::new(Vec::new()));
    let source = Recording { inner: PatternSource::new(), starts: Arc::clone(&starts) };
    let emulator = Emulator::start(config, Box::new(source)).unwrap();
    let mut driver_config = lidar_config(&link);
    driver_config.stall_periods = 20; // no stall restart on a loaded machine: none may be lost
    let mut driver = LidarDriver::new(driver_config);
    let mut indices = Vec::new();
    let mut worst_stamp_error_s: f64 = 0.0;
    let mut last_unwrapped = 0;
    while indices.len() < 100 {
        let Some(scan) = driver.poll(Duration::from_secs(3)) else {
            panic!("no scan: {:?} {:?}", driver.last_error(), driver.counters());
        };
        let k = check_pattern(scan);
        assert!(scan.sensor_ms_unwrapped > last_unwrapped || indices.is_empty());
        last_unwrapped = scan.sensor_ms_unwrapped;
        // The scan stamp is step 44 of the scan the emulator measured.
        let truth = starts.lock().unwrap()[k as usize].add_secs_f64(44.0 * 60.0 / (600.0 * 1024.0));
        worst_stamp_error_s = worst_stamp_error_s.max(scan.scan_stamp.secs_since(truth).abs());
        assert!((scan.beam_stamp(1).secs_since(scan.scan_stamp) - 97.65625e-6).abs() < 1e-8);
        // Step 44 is 340 steps right of AFRT 384: −2.0862 rad, like the CARMEN log's start angle.
        assert!((scan.angle_min() + 340.0 * std::f64::consts::TAU / 1024.0).abs() < 1e-12);
        assert!((scan.angle_increment() - std::f64::consts::TAU / 1024.0).abs() < 1e-15);
        indices.push(k);
    }
    assert!(indices.windows(2).all(|w| w[1] == w[0] + 1), "consecutive scans, none lost: {indices:?}");
    let info = driver.info().unwrap();
    assert_eq!(info.params.first_step, 44);
    assert_eq!(info.params.front_step, 384);
    assert!(info.version.product.contains("URG-04LX"));
    let c = driver.counters();
    assert_eq!((c.connects, c.scans, c.checksum_errors, c.malformed), (1, 100, 0, 0));
    assert_eq!(c.scip11_switches, u64::from(start_in_scip11));
    assert_eq!(c.timestamp_wraps, 1, "the 24-bit clock wrapped once");
    assert_eq!(driver.state(), LidarState::Streaming);
    println!("scip11={start_in_scip11}: worst |scan_stamp − truth| = {:.3} ms", worst_stamp_error_s * 1e3);
    // Generous: the mapping is TM-calibrated on a pty, so it is good to a few ms; 25 ms would
    // mean a wrong step offset or a wrong period.
    assert!(worst_stamp_error_s < 0.025, "{worst_stamp_error_s}");
    emulator.stop().unwrap();
}

#[test]
fn handshake_and_100_scans() {
    with_timeout(60, || stream_100(false));
}

#[test]
fn handshake_and_100_scans_from_scip11() {
    with_timeout(60, || stream_100(true));
}

#[test]
fn leaves_a_stuck_time_adjust_mode() {
    with_timeout(30, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.025;
        let emulator = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        {
            // Someone left the sensor in TM mode.
            use std::io::{Read, Write};
            let mut f = std::fs::OpenOptions::new().read(true).write(true).open(&link).unwrap();
            f.write_all(b"TM0\n").unwrap();
            let mut buf = [0u8; 9];
            f.read_exact(&mut buf).unwrap();
            assert_eq!(&buf, b"TM0\n00P\n\n");
        }
        let mut driver = LidarDriver::new(lidar_config(&link));
        for _ in 0..5 {
            let scan = driver.poll(Duration::from_secs(3)).expect("scan");
            check_pattern(scan);
        }
        assert_eq!(driver.counters().tm_mode_exits, 1);
        emulator.stop().unwrap();
    });
}

#[test]
fn tracks_a_drifting_sensor_clock() {
    with_timeout(60, || {
        // The sensor clock runs 1 % fast: after 4 s an offset fixed at connect would be 40 ms off.
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.01;
        config.clock_drift_ppm = 10_000.0;
        let starts = Arc::new(Mutex::new(Vec::new()));
        let source = Recording { inner: PatternSource::new(), starts: Arc::clone(&starts) };
        let emulator = Emulator::start(config, Box::new(source)).unwrap();
        let mut driver_config = lidar_config(&link);
        driver_config.stall_periods = 20;
        let mut driver = LidarDriver::new(driver_config);
        let mut errors = Vec::new();
        for _ in 0..400 {
            let scan = driver.poll(Duration::from_secs(3)).expect("scan");
            let k = check_pattern(scan) as usize;
            let truth = starts.lock().unwrap()[k].add_secs_f64(44.0 * 60.0 / (600.0 * 1024.0));
            errors.push(scan.scan_stamp.secs_since(truth));
        }
        let late = errors[300..].iter().fold(0.0f64, |m, e| m.max(e.abs()));
        println!("drifting clock: |error| over the last 100 scans ≤ {:.3} ms (first scan {:.3} ms)", late * 1e3, errors[0] * 1e3);
        assert!(late < 0.010, "drift not tracked: {late} s");
        emulator.stop().unwrap();
    });
}

/// Like the simulator's world source, which waits until the plant has passed the sweep's last
/// step before it casts: the reply leaves ~71 ms after step 0, as a real URG's does (it sends
/// after the sweep). The stamp must still be step 44 of the sweep, not the reply's arrival.
struct SweepTime<S>(S);

impl<S: sim::emulator::RangeSource> sim::emulator::RangeSource for SweepTime<S> {
    fn fill(&mut self, scan_start: shared_types::Stamp, ranges_mm: &mut [u16; sim::emulator::STEPS]) -> bool {
        let last = scan_start.add_secs_f64(725.0 * 60.0 / (600.0 * 1024.0));
        while shared_types::Stamp::now() < last {
            std::thread::sleep(Duration::from_millis(1));
        }
        self.0.fill(scan_start, ranges_mm)
    }
}

#[test]
fn stamps_a_sweep_at_its_first_step_when_the_reply_follows_the_sweep() {
    with_timeout(60, || {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let config = EmulatorConfig::new(&link); // 100 ms scans, as the URG-04LX
        let starts = Arc::new(Mutex::new(Vec::new()));
        let source = SweepTime(Recording { inner: PatternSource::new(), starts: Arc::clone(&starts) });
        let emulator = Emulator::start(config, Box::new(source)).unwrap();
        let mut driver_config = lidar_config(&link);
        driver_config.stall_periods = 20;
        let mut driver = LidarDriver::new(driver_config);
        let mut errors = Vec::new();
        for _ in 0..60 {
            let scan = driver.poll(Duration::from_secs(3)).expect("scan");
            let k = check_pattern(scan) as usize;
            let truth = starts.lock().unwrap()[k].add_secs_f64(44.0 * 60.0 / (600.0 * 1024.0));
            errors.push(scan.scan_stamp.secs_since(truth));
        }
        let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        println!("reply after the sweep: scan_stamp − truth mean {:.3} ms, worst |…| {:.3} ms", mean * 1e3, worst * 1e3);
        assert!(worst < 0.005, "stamps off by up to {worst} s (mean {mean} s)");
        emulator.stop().unwrap();
    });
}
