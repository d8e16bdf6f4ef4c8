//! Replay of a CARMEN log (`RAWLASER1`/`FLASER`) as a range source. Ranges below 0.020 m are the
//! URG's error codes as recorded (0.007 m = code 7) and are sent as such (scip2.md §4).

use std::path::Path;

use shared_types::carmen::{read_log, CarmenError, Entry, LaserScan};
use shared_types::Stamp;

use super::source::{RangeSource, STEPS};

/// Angle of one step (rad): 2π / 1024 (scip2.md §4).
const STEP_ANGLE: f64 = std::f64::consts::TAU / 1024.0;
/// The step straight ahead (AFRT).
const FRONT_STEP: f64 = 384.0;

/// Plays the laser scans of a log in order, one per emulated scan.
#[derive(Debug, Clone)]
pub struct CarmenReplay {
    scans: Vec<[u16; STEPS]>,
    next: usize,
    looping: bool,
}

/// Metres to the URG's millimetres; below 20 mm the value is an error code and kept as such.
pub fn metres_to_mm(range_m: f64) -> u16 {
    if !range_m.is_finite() || range_m <= 0.0 {
        return 0;
    }
    (range_m * 1000.0).round().min(f64::from(u16::MAX)) as u16
}

/// Puts one logged scan onto the URG's steps: beam i at angle start + i·increment goes to the
/// nearest step; steps no beam reaches read 0 (error code "no echo").
pub fn scan_to_steps(scan: &LaserScan) -> [u16; STEPS] {
    let mut steps = [0u16; STEPS];
    for (i, &r) in scan.ranges.iter().enumerate() {
        let angle = scan.start_angle + i as f64 * scan.angle_increment;
        let step = (angle / STEP_ANGLE + FRONT_STEP).round();
        if (0.0..STEPS as f64).contains(&step) {
            steps[step as usize] = metres_to_mm(r);
        }
    }
    steps
}

impl CarmenReplay {
    /// Reads every laser scan of the log at `path`.
    pub fn open(path: &Path, looping: bool) -> Result<CarmenReplay, CarmenError> {
        let scans = read_log(path)?
            .iter()
            .filter_map(|e| match e {
                Entry::Laser(scan) => Some(scan_to_steps(scan)),
                _ => None,
            })
            .collect::<Vec<_>>();
        if scans.is_empty() {
            return Err(CarmenError { file: path.to_path_buf(), line: 0, reason: "no RAWLASER1/FLASER scan in the log".into() });
        }
        Ok(CarmenReplay { scans, next: 0, looping })
    }

    /// The scans, as steps 0..=768 in mm (what the emulator will send).
    pub fn scans(&self) -> &[[u16; STEPS]] {
        &self.scans
    }
}

impl RangeSource for CarmenReplay {
    fn fill(&mut self, _scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool {
        if self.next >= self.scans.len() {
            if !self.looping {
                return false;
            }
            self.next = 0;
        }
        match self.scans.get(self.next) {
            Some(scan) => {
                *ranges_mm = *scan;
                self.next += 1;
                true
            }
            None => false,
        }
    }
}
