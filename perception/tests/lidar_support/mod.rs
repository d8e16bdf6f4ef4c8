//! Helpers for the driver ↔ emulator tests: watchdog, config, the pattern check.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use perception::lidar::LidarScan;
use shared_types::config::perception::Lidar;
use shared_types::Stamp;
use sim::emulator::{PatternSource, RangeSource, STEPS};

/// Runs `body` on a thread; fails the test if it does not finish within `secs`.
pub fn with_timeout<F: FnOnce() + Send + 'static>(secs: u64, body: F) {
    let (tx, rx) = std::sync::mpsc::channel();
    let t = std::thread::spawn(move || {
        body();
        let _ = tx.send(());
    });
    match rx.recv_timeout(Duration::from_secs(secs)) {
        Ok(()) => t.join().unwrap(),
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
            if let Err(p) = t.join() {
                std::panic::resume_unwind(p)
            }
        }
        Err(_) => panic!("test did not finish within {secs} s"),
    }
}

/// The driver config for a device (steps 44…725, fast reconnects).
pub fn lidar_config(device: &Path) -> Lidar {
    Lidar {
        device: device.to_path_buf(),
        baud_rate: 115_200,
        first_step: 44,
        last_step: 725,
        cluster: 1,
        stall_periods: 3,
        reconnect_initial_s: 0.05,
        reconnect_max_s: 0.4,
    }
}

/// The scan index of a PatternSource scan, after checking every beam is exactly as served.
pub fn check_pattern(scan: &LidarScan) -> u64 {
    assert_eq!(scan.len, 682);
    let k = PatternSource::index_of(scan.ranges()[0]);
    for (i, &r) in scan.ranges().iter().enumerate() {
        assert_eq!(r, PatternSource::range(k, 44 + i), "scan {k} beam {i}");
    }
    k
}

/// A source that records the host time of each scan it fills.
pub struct Recording<S> {
    pub inner: S,
    pub starts: Arc<Mutex<Vec<Stamp>>>,
}

impl<S: RangeSource> RangeSource for Recording<S> {
    fn fill(&mut self, scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool {
        let more = self.inner.fill(scan_start, ranges_mm);
        if more {
            self.starts.lock().unwrap().push(scan_start);
        }
        more
    }
}
