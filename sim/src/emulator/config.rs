//! Emulator configuration (serde, `deny_unknown_fields`, so a scenario TOML can embed it).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Which device the emulator pretends to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// URG-04LX-UG01, firmware 3.4.03 (the VV/PP of scip2.md §3).
    #[default]
    Urg04lxUg01,
    /// The older URG-04LX (RS-232C and USB).
    Urg04lx,
    /// Not a URG: a modem-like device answering every line with `ERROR` (for the driver's
    /// "not a URG" path).
    NotUrg,
}

/// A fault that starts after a number of served scans and lasts a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedFault {
    /// Starts once this many scan replies were sent in total.
    pub after_scans: u64,
    /// How long it lasts (s).
    pub duration_s: f64,
}

/// Fault injection (issue 3): line corruption and loss, stalls, unplug/replug.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Fraction (0…1) of sent lines with one byte corrupted (low bit flipped, so the sum fails).
    pub corrupt_line_fraction: f64,
    /// Fraction (0…1) of sent lines dropped whole (with their LF).
    pub drop_line_fraction: f64,
    /// Only scan replies are corrupted/dropped (not the handshake), when true.
    pub scan_lines_only: bool,
    /// Seed of the fault generator (same seed, same faults).
    pub seed: u64,
    /// Send and answer nothing for a while.
    pub stall: Option<TimedFault>,
    /// Close the pty and remove the symlink, then come back on a new pty at the same symlink.
    pub unplug: Option<TimedFault>,
}

/// The emulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorConfig {
    /// Symlink to the pty slave, where the driver is pointed (e.g. `/tmp/robot-lidar`).
    pub link_path: PathBuf,
    /// Device identity.
    #[serde(default)]
    pub model: Model,
    /// Boot in SCIP 1.1 (old URG-04LX firmware), so the driver must send `SCIP2.0`.
    #[serde(default)]
    pub start_in_scip11: bool,
    /// Time between scans (s); 0.1 on the URG-04LX (600 rpm). Tests may speed it up; PP still
    /// reports 600 rpm.
    #[serde(default = "default_scan_period_s")]
    pub scan_period_s: f64,
    /// The sensor's ms clock at power-on (so a test can reproduce a capture's timestamp).
    #[serde(default)]
    pub clock_start_ms: u32,
    /// Sensor clock rate error (ppm; positive runs fast), to exercise the driver's drift tracking.
    #[serde(default)]
    pub clock_drift_ppm: f64,
    /// `SERI` of VV.
    #[serde(default = "default_serial")]
    pub serial: String,
    /// Faults to inject.
    #[serde(default)]
    pub faults: FaultConfig,
}

fn default_scan_period_s() -> f64 {
    0.1
}

fn default_serial() -> String {
    "H1510998".into()
}

impl EmulatorConfig {
    /// A fault-free URG-04LX-UG01 at `link_path`.
    pub fn new(link_path: impl Into<PathBuf>) -> EmulatorConfig {
        EmulatorConfig {
            link_path: link_path.into(),
            model: Model::default(),
            start_in_scip11: false,
            scan_period_s: default_scan_period_s(),
            clock_start_ms: 0,
            clock_drift_ppm: 0.0,
            serial: default_serial(),
            faults: FaultConfig::default(),
        }
    }

    /// Problems with the values, each naming the key.
    pub fn check(&self) -> Result<(), String> {
        let f = &self.faults;
        if self.link_path.as_os_str().is_empty() {
            return Err("link_path: must name a path for the pty symlink".into());
        }
        if !(self.scan_period_s.is_finite() && self.scan_period_s >= 0.001) {
            return Err(format!("scan_period_s: must be ≥ 0.001 s, got {}", self.scan_period_s));
        }
        if !self.clock_drift_ppm.is_finite() || self.clock_drift_ppm.abs() > 10_000.0 {
            return Err(format!("clock_drift_ppm: must be within ±10000, got {}", self.clock_drift_ppm));
        }
        for (key, v) in [("faults.corrupt_line_fraction", f.corrupt_line_fraction), ("faults.drop_line_fraction", f.drop_line_fraction)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{key}: must be in 0…1, got {v}"));
            }
        }
        for (key, t) in [("faults.stall", f.stall), ("faults.unplug", f.unplug)] {
            if let Some(t) = t {
                if !(t.duration_s.is_finite() && t.duration_s >= 0.0) {
                    return Err(format!("{key}.duration_s: must be ≥ 0, got {}", t.duration_s));
                }
            }
        }
        Ok(())
    }
}
