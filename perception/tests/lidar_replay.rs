//! Replay of the real run `mines-exp1.clf` through the emulator and the driver over a pty: every
//! scan comes back unchanged (ranges in mm equal, error codes preserved), in order.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod lidar_support;

use std::path::PathBuf;
use std::time::Duration;

use lidar_support::{lidar_config, with_timeout};
use perception::lidar::LidarDriver;
use shared_types::carmen::{read_log, Entry};
use sim::emulator::{CarmenReplay, Emulator, EmulatorConfig};

fn log_path() -> PathBuf {
    // The real run, committed gzip-compressed so that a clone alone runs this test.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/mines-exp1.clf.gz")
}

#[test]
fn mines_exp1_round_trips_through_emulator_and_driver() {
    let path = log_path();
    assert!(path.is_file(), "{} is missing from the repository", path.display());
    with_timeout(120, move || {
        // What the log says, in mm, independently of the replay source.
        let logged: Vec<Vec<u16>> = read_log(&path)
            .unwrap()
            .into_iter()
            .filter_map(|e| match e {
                Entry::Laser(s) => Some(s.ranges.iter().map(|r| (r * 1000.0).round() as u16).collect()),
                _ => None,
            })
            .collect();
        // The data README says 757 scans; the file holds 756 RAWLASER1 lines (and 756 ODOM).
        assert_eq!(logged.len(), 756);
        assert!(logged.iter().all(|r| r.len() == 682));
        let codes_in_log: usize = logged.iter().map(|r| r.iter().filter(|&&v| v < 20).count()).sum();

        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.01; // 10× real time, to keep the test short
        let emulator = Emulator::start(config, Box::new(CarmenReplay::open(&path, false).unwrap())).unwrap();
        // A loaded CI machine must not trigger a stall restart here (that would lose scans).
        let mut driver_config = lidar_config(&link);
        driver_config.stall_periods = 20;
        let mut driver = LidarDriver::new(driver_config);
        let mut codes_received = 0;
        for (i, want) in logged.iter().enumerate() {
            let scan = match driver.poll(Duration::from_secs(5)) {
                Some(s) => s,
                None => panic!("scan {i}: none: {:?} {:?}", driver.last_error(), driver.counters()),
            };
            assert_eq!(scan.ranges(), &want[..], "scan {i}");
            codes_received += scan.error_count();
        }
        assert_eq!(codes_received, codes_in_log);
        println!("{} scans, {codes_in_log} error codes preserved, counters {:?}", logged.len(), driver.counters());
        let c = driver.counters();
        assert_eq!((c.scans, c.checksum_errors, c.malformed, c.connects), (756, 0, 0, 1));
        // The replay ended: no 757th scan.
        assert!(driver.poll(Duration::from_millis(300)).is_none());
        assert!(emulator.counters().source_ended);
        emulator.stop().unwrap();
    });
}
