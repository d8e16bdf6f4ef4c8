//! One map-building run from a log file: the library function both `robot map build` and
//! `perception bench slam` call (the CLIs only parse arguments, show progress and print).

use std::path::Path;
use std::time::Instant;

use serde_json::json;
use shared_types::carmen_log::{read_log_lenient, BadLine};
use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use super::input::{scans_from_entries, InputStats};
use super::{build, occupancy, Progress, SlamConfig, SlamResult};

/// A run that failed.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The log cannot be read.
    #[error(transparent)]
    Log(#[from] shared_types::carmen_log::LogError),
    /// The MCAP recording cannot be read or has no `robot/scan`.
    #[error(transparent)]
    Recording(#[from] crate::replay::ReplayError),
    /// The log has no usable laser lines.
    #[error("{file}: no laser scans (RAWLASER1/FLASER/ROBOTLASER1 with odometry); {laser_lines} laser lines, {bad_lines} bad lines{first_bad}")]
    NoScans {
        /// The file.
        file: String,
        /// Laser lines seen.
        laser_lines: usize,
        /// Lines skipped.
        bad_lines: usize,
        /// The first bad line, if any.
        first_bad: String,
    },
    /// The builder refused.
    #[error(transparent)]
    Slam(#[from] super::SlamError),
    /// The grid would be too large.
    #[error("{file}: the map would exceed {max} cells at {resolution} m; the poses diverged or the resolution is too fine")]
    GridTooLarge {
        /// The file.
        file: String,
        /// The cap.
        max: usize,
        /// Requested resolution.
        resolution: f64,
    },
}

/// What a run produced.
#[derive(Debug)]
pub struct Session {
    /// Stamp per scan (the log's ipc timestamp).
    pub stamps: Vec<f64>,
    /// The builder's output.
    pub result: SlamResult,
    /// The grid.
    pub grid: OccupancyGrid,
    /// Lines skipped.
    pub bad_lines: Vec<BadLine>,
    /// Input counters.
    pub input: InputStats,
    /// Wall time of reading + building + grid (s).
    pub wall_s: f64,
    /// Last stamp − first stamp (s).
    pub log_duration_s: f64,
}

impl Session {
    /// (stamp, pose) per scan.
    pub fn trajectory(&self) -> Vec<(f64, Pose2)> {
        self.stamps.iter().copied().zip(self.result.poses.iter().copied()).collect()
    }

    /// Log duration / wall time.
    pub fn realtime_factor(&self) -> f64 {
        if self.wall_s > 0.0 { self.log_duration_s / self.wall_s } else { 0.0 }
    }

    /// `report.json`.
    pub fn report(&self, log: &Path, config: &SlamConfig) -> serde_json::Value {
        json!({
            "log": log.display().to_string(),
            "scans": self.result.stats.scans,
            "submaps": self.result.stats.submaps,
            "loop_closures": self.result.stats.loop_closures,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor(),
            "log_duration_s": self.log_duration_s,
            "stats": self.result.stats,
            "fine_refinement": self.result.fine,
            "input": self.input,
            "bad_lines": self.bad_lines,
            "loop_closure_list": self.result.loop_closures,
            "map": { "width": self.grid.width, "height": self.grid.height, "resolution": self.grid.resolution,
                     "origin": [self.grid.origin.x, self.grid.origin.y, self.grid.origin.theta] },
            "config": config,
        })
    }
}

/// Reads a log and builds the map: one of our MCAP recordings (by its magic bytes; scans and
/// the model pose at each scan's stamp, see [`super::mcap_input`]) or a CARMEN log.
/// `default_mount`: laser pose in `base` for scans that carry none (RAWLASER, a recording
/// without its robot.toml).
pub fn run_log(log: &Path, config: &SlamConfig, default_mount: Pose2, progress: &mut dyn Progress) -> Result<Session, SessionError> {
    let start = Instant::now();
    let file = log.display().to_string();
    let (scans, input, bad_lines) = if super::mcap_input::is_mcap(log) {
        let (scans, input) = super::mcap_input::scans_from_recording(log, default_mount)?;
        (scans, input, Vec::new())
    } else {
        let parsed = read_log_lenient(log)?;
        for bad in parsed.bad_lines.iter().take(20) {
            tracing::warn!("{file}:{}: skipped: {}", bad.line, bad.reason);
        }
        let (scans, input) = scans_from_entries(&parsed.entries, default_mount);
        (scans, input, parsed.bad_lines)
    };
    if scans.is_empty() {
        let first_bad = bad_lines.first().map(|b| format!(" (first: line {}: {})", b.line, b.reason)).unwrap_or_default();
        return Err(SessionError::NoScans { file, laser_lines: input.laser_lines, bad_lines: bad_lines.len(), first_bad });
    }
    let result = build(&scans, config, &file, progress)?;
    // The grid from the sweeps de-skewed by the optimised trajectory's own motion.
    let grid = occupancy::grid(&super::deskew::with_poses(&scans, &result.poses), &result.poses, config.resolution, config.match_range)
        .ok_or(SessionError::GridTooLarge { file, max: occupancy::MAX_CELLS, resolution: config.resolution })?;
    let stamps: Vec<f64> = scans.iter().map(|s| s.stamp).collect();
    let log_duration_s = stamps.last().copied().unwrap_or(0.0) - stamps.first().copied().unwrap_or(0.0);
    Ok(Session { stamps, result, grid, bad_lines, input, wall_s: start.elapsed().as_secs_f64(), log_duration_s })
}

/// Peak resident set of this process (MB), from `/proc/self/status` `VmHWM`; 0 when unknown.
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()))
        .map_or(0.0, |kb| kb / 1024.0)
}
