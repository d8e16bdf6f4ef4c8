//! `configs/perception.toml`: lidar, scan filters, localisation and planning (thesis §4–§7).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{resolve, Problems, Validate};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// The map to localise and plan on.
    pub map: MapFile,
    /// The sensor.
    pub lidar: Lidar,
    /// Scan filters, thesis §6 steps 1–4.
    pub filters: Filters,
    /// Unknown-obstacle filter, thesis §6 step 5 and 7.
    pub obstacles: Obstacles,
    /// Scan matching, thesis §6 step 6.
    pub icp: Icp,
    /// Too-close stop, thesis §6 step 2.
    pub too_close: TooClose,
    /// Path planning and replanning, thesis §7.
    pub planner: Planner,
    /// Where perception's threads run (issue #17); absent: anywhere.
    #[serde(default)]
    pub threads: Threads,
}

/// `[threads]`: CPU affinity of perception's threads, set as they start (threads inherit it).
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Threads {
    /// The CPUs of the per-scan path: the main thread (filters, matching, planning, publishing)
    /// and the lidar driver; empty: all. On a 2-core robot the cycle's core (rt-loop.toml
    /// `[realtime] core`), where the SCHED_FIFO cycle preempts them, with the relay on the other
    /// (`relay_core`): the relay's scan poll then never spins on perception's core.
    #[serde(default)]
    pub cores: Vec<usize>,
    /// The CPUs of the global search thread (50–120 ms a scan, whenever it is idle, issue 13);
    /// empty: all. Not the per-scan path's: next to it the search halves the pipeline's share of
    /// that core (measured: heartbeat lost 60 times in one run, issue 17); on the relay's core the
    /// relay's bounded scan poll only delays it.
    #[serde(default)]
    pub search_cores: Vec<usize>,
}

/// `[map]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    /// map_server YAML, relative to this config file.
    pub yaml: PathBuf,
}

/// `[lidar]`: the URG-04LX over SCIP 2.0 (scip2.md).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lidar {
    /// Serial device (`/dev/ttyACM0` on the robot; the simulator's pty symlink in simulation).
    pub device: PathBuf,
    /// Bit rate (ignored over USB; used over RS-232C).
    pub baud_rate: u32,
    /// First step to measure (44 on the URG-04LX).
    pub first_step: u32,
    /// Last step to measure (725).
    pub last_step: u32,
    /// Cluster count (1 = every step).
    pub cluster: u32,
    /// Restart streaming when no scan came for this many scan periods.
    pub stall_periods: u32,
    /// First reconnect delay after the device vanished (s); doubles up to `reconnect_max_s`.
    pub reconnect_initial_s: f64,
    /// Longest reconnect delay (s).
    pub reconnect_max_s: f64,
}

/// `[filters]`, thesis §6 steps 1, 3, 4.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Filters {
    /// Median window over neighbouring beams (odd; thesis 5).
    pub median_window: usize,
    /// Reduction filter radius r (thesis 0.02 m).
    pub reduction_radius_m: f64,
    /// Points this close to the sensor are self-hits and removed (thesis ±0.05 m).
    pub self_hit_radius_m: f64,
    /// Ranges beyond this are dropped (m).
    pub max_range_m: f64,
    /// Tracking scans taken while turning are de-skewed by the turn rate of the last matches
    /// (perception `track_deskew.rs`, issues 13/17). Absent (false) in the configs attached to
    /// older recordings, so `perception replay` still reproduces their fixes bit for bit.
    #[serde(default)]
    pub deskew_turns: bool,
}

/// `[obstacles]`, thesis §6.5/§6.7.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacles {
    /// d1: a point farther than this from the previous filtered scan … (thesis 0.1 m)
    pub scan_distance_m: f64,
    /// d2: … and farther than this from the map is an unknown object (thesis 0.3 m).
    pub map_distance_m: f64,
    /// After matching, points farther than this from the map are obstacle points (thesis 0.1 m).
    pub extraction_distance_m: f64,
}

/// `[icp]`, thesis §6.6.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Icp {
    /// Iteration limit (thesis 30).
    pub max_iterations: u32,
    /// A match with a final RMS above this is rejected (thesis 0.035 m).
    pub reject_rms_m: f64,
    /// Correspondence distance limit of the first iteration (m).
    pub max_correspondence_start_m: f64,
    /// Correspondence distance limit it shrinks to (m).
    pub max_correspondence_end_m: f64,
    /// Converged when an update moves less than this (m) …
    pub converge_translation_m: f64,
    /// … and turns less than this (rad).
    pub converge_rotation_rad: f64,
    /// Fewer inliers than this fraction of the points rejects the match.
    pub min_inlier_ratio: f64,
}

/// `[too_close]`, thesis §6 step 2.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TooClose {
    /// Margin beyond the robot outline (thesis 0.05 m).
    pub margin_m: f64,
    /// Stop when more than this many beams fall inside (thesis 5).
    pub max_beams: u32,
}

/// How unknown map cells are planned around.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnknownCells {
    /// Unknown is an obstacle (safe default).
    Obstacle,
    /// Unknown is free.
    Free,
}

/// `[planner]`, thesis §7.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Planner {
    /// Inflation of obstacles (thesis 0.43 m).
    pub safety_distance_m: f64,
    /// How unknown cells count.
    pub unknown_cells: UnknownCells,
    /// A goal in the inflated band is moved to the nearest reachable free cell within this (m).
    pub goal_tolerance_m: f64,
    /// Spacing of the resampled path (m).
    pub path_spacing_m: f64,
    /// Replan when an obstacle point is within (safety distance − this) of the path ahead (m).
    pub replan_margin_m: f64,
    /// Obstacle points stay in the overlay this long after last seen (s).
    pub obstacle_persistence_s: f64,
    /// Speed limit of the time law (m/s).
    pub v_max_mps: f64,
    /// Acceleration limit of the time law (m/s²).
    pub a_max_mps2: f64,
    /// Yaw-rate limit of the time law (rad/s).
    pub omega_max_radps: f64,
    /// Yaw-acceleration limit of the time law (rad/s²).
    pub alpha_max_radps2: f64,
    /// Wheel-speed limit of the time law (m/s).
    pub wheel_speed_max_mps: f64,
    /// Below this clearance (m) the speed is scaled down linearly towards `slow_speed_factor`.
    pub slow_clearance_m: f64,
    /// Fraction of v_max kept at the inflation boundary, 0…1.
    pub slow_speed_factor: f64,
    /// String pulling keeps this much beyond the safety distance where it can, so smoothing has
    /// room to round corners without entering the inflated band (m).
    #[serde(default = "default_smoothing_margin_m")]
    pub smoothing_margin_m: f64,
    /// Point spacing while smoothing (m); the result is then resampled to `path_spacing_m`.
    #[serde(default = "default_smoothing_spacing_m")]
    pub smoothing_spacing_m: f64,
    /// Iterations of the thesis's gradient smoothing (§7).
    #[serde(default = "default_smoothing_iterations")]
    pub smoothing_iterations: u32,
}

fn default_smoothing_margin_m() -> f64 {
    0.05
}

fn default_smoothing_spacing_m() -> f64 {
    0.1
}

fn default_smoothing_iterations() -> u32 {
    20
}

impl PerceptionConfig {
    /// The map YAML resolved against the config file's directory.
    pub fn map_yaml(&self, base_dir: &Path) -> PathBuf {
        resolve(base_dir, &self.map.yaml)
    }
}

impl Validate for PerceptionConfig {
    fn validate(&self, base_dir: &Path, p: &mut Problems) {
        p.file_exists("map.yaml", &self.map_yaml(base_dir));
        let l = &self.lidar;
        if l.device.as_os_str().is_empty() {
            p.push("lidar.device", "must name a serial device");
        }
        if l.baud_rate == 0 {
            p.push("lidar.baud_rate", "must be > 0");
        }
        if l.first_step > l.last_step {
            p.push("lidar.first_step", format!("{} is after last_step {}", l.first_step, l.last_step));
        }
        if l.last_step > 768 {
            p.push("lidar.last_step", format!("must be ≤ 768 (URG-04LX steps 0…768), got {}", l.last_step));
        }
        if !(1..=99).contains(&l.cluster) {
            p.push("lidar.cluster", format!("must be in 1…99, got {}", l.cluster));
        }
        if l.stall_periods == 0 {
            p.push("lidar.stall_periods", "must be > 0");
        }
        p.positive("lidar.reconnect_initial_s", l.reconnect_initial_s);
        p.positive("lidar.reconnect_max_s", l.reconnect_max_s);
        if l.reconnect_max_s < l.reconnect_initial_s {
            p.push("lidar.reconnect_max_s", "must be ≥ reconnect_initial_s");
        }
        let f = &self.filters;
        if f.median_window == 0 || f.median_window.is_multiple_of(2) {
            p.push("filters.median_window", format!("must be odd and ≥ 1, got {}", f.median_window));
        }
        p.non_negative("filters.reduction_radius_m", f.reduction_radius_m);
        p.non_negative("filters.self_hit_radius_m", f.self_hit_radius_m);
        p.positive("filters.max_range_m", f.max_range_m);
        let o = &self.obstacles;
        p.positive("obstacles.scan_distance_m", o.scan_distance_m);
        p.positive("obstacles.map_distance_m", o.map_distance_m);
        p.positive("obstacles.extraction_distance_m", o.extraction_distance_m);
        let i = &self.icp;
        if i.max_iterations == 0 {
            p.push("icp.max_iterations", "must be > 0");
        }
        p.positive("icp.reject_rms_m", i.reject_rms_m);
        p.positive("icp.max_correspondence_start_m", i.max_correspondence_start_m);
        p.positive("icp.max_correspondence_end_m", i.max_correspondence_end_m);
        if i.max_correspondence_end_m > i.max_correspondence_start_m {
            p.push("icp.max_correspondence_end_m", "must be ≤ max_correspondence_start_m (the limit shrinks)");
        }
        p.positive("icp.converge_translation_m", i.converge_translation_m);
        p.positive("icp.converge_rotation_rad", i.converge_rotation_rad);
        p.in_range("icp.min_inlier_ratio", i.min_inlier_ratio, 0.0, 1.0);
        p.non_negative("too_close.margin_m", self.too_close.margin_m);
        let pl = &self.planner;
        p.positive("planner.safety_distance_m", pl.safety_distance_m);
        p.non_negative("planner.goal_tolerance_m", pl.goal_tolerance_m);
        p.positive("planner.path_spacing_m", pl.path_spacing_m);
        p.non_negative("planner.replan_margin_m", pl.replan_margin_m);
        if pl.replan_margin_m >= pl.safety_distance_m {
            p.push("planner.replan_margin_m", "must be below safety_distance_m");
        }
        p.non_negative("planner.obstacle_persistence_s", pl.obstacle_persistence_s);
        p.positive("planner.v_max_mps", pl.v_max_mps);
        p.positive("planner.a_max_mps2", pl.a_max_mps2);
        p.positive("planner.omega_max_radps", pl.omega_max_radps);
        p.positive("planner.alpha_max_radps2", pl.alpha_max_radps2);
        p.positive("planner.wheel_speed_max_mps", pl.wheel_speed_max_mps);
        p.non_negative("planner.slow_clearance_m", pl.slow_clearance_m);
        p.in_range("planner.slow_speed_factor", pl.slow_speed_factor, 0.01, 1.0);
        p.non_negative("planner.smoothing_margin_m", pl.smoothing_margin_m);
        p.positive("planner.smoothing_spacing_m", pl.smoothing_spacing_m);
        for (key, cores) in [("threads.cores", &self.threads.cores), ("threads.search_cores", &self.threads.search_cores)] {
            if let Some(c) = cores.iter().find(|&&c| c >= 1024) {
                p.push(key, format!("must be CPU numbers below 1024, got {c}"));
            }
            if let Some((i, c)) = cores.iter().enumerate().find(|(i, c)| cores[..*i].contains(c)) {
                p.push(key, format!("CPU {c} is listed twice (entry {})", i + 1));
            }
        }
    }
}
