//! What a run did, as `robot run` prints it (and `--json`).

use serde::Serialize;

/// The summary of one run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    /// The scenario file.
    pub scenario: String,
    /// The map perception localised and planned on (the scenario's).
    pub map: String,
    /// `done`, `timeout`, `fault`, `interrupted`, `child died: …`.
    pub outcome: String,
    /// rt-loop reported done, the true pose (sim/truth) is within the tolerances of the goal,
    /// and there was no collision.
    pub success: bool,
    /// Why `success` is false, in words (`null` on success).
    pub failure: Option<String>,
    /// From start command to the end (s).
    pub time_s: f64,
    /// Length of the first plan (m).
    pub planned_path_length_m: f64,
    /// Distance the robot really drove (sim/truth) (m).
    pub driven_distance_m: f64,
    /// |true position − goal| at the end (m).
    pub final_position_error_m: f64,
    /// |true heading − θ_end| at the end (deg).
    pub final_heading_error_deg: f64,
    /// The position tolerance `success` used (m).
    pub position_tolerance_m: f64,
    /// The heading tolerance `success` used (deg).
    pub heading_tolerance_deg: f64,
    /// Smallest distance from the footprint to anything (m), from sim/truth.
    pub min_clearance_m: f64,
    /// Smallest distance from the robot's centre (`base`) to a wall of the map (m): what the
    /// planner's safety distance keeps (thesis §7), measured on the true path.
    pub min_center_clearance_m: f64,
    /// Contacts with walls or obstacles.
    pub collisions: u32,
    /// Where and when (s after the start command) the last contact began, if any: [t, x, y].
    pub last_collision: Option<[f64; 3]>,
    /// New plans after the first.
    pub replans: u64,
    /// Times rt-loop entered Blocked (its own counter: too close, no path and blind together).
    pub stops: u32,
    /// Of those, stops for something inside the stop zone.
    pub too_close_stops: u32,
    /// Of those, stops because perception had no path to the goal.
    pub no_path_stops: u32,
    /// Of those, stops because the newest too-close verdict was about an old scan (reason
    /// `blind`: the lidar or perception stalled while the robot moved).
    pub blind_stops: u32,
    /// Times rt-loop stood because perception was lost (Blocked, reason `lost`; issue 13).
    pub lost: u32,
    /// Global relocalisations: pose fixes perception published as a reset, seen after the
    /// launcher connected (the first fix of a run without an initial pose may come before).
    pub relocalisations: u32,
    /// Dead reckoning (issue 18): episodes rt-loop drove on without pose fixes (`Status.flags`
    /// DEAD_RECKONING).
    pub dead_reckoning_episodes: u32,
    /// The longest dead-reckoning episode: model distance driven with the flag set (m).
    pub dead_reckoning_m_max: f64,
    /// Why there was no path at the end, if there was none.
    pub no_path_reason: Option<String>,
    /// Times rt-loop entered Fault.
    pub faults: u32,
    /// The reason of each fault, in order (`heartbeat_lost`, `pose_fix_lost`, …).
    pub fault_reasons: Vec<String>,
    /// rt-loop cycles that overran.
    pub loop_overruns: u64,
    /// rt-loop cycles run.
    pub loop_cycles: u64,
    /// Pose fixes applied by rt-loop.
    pub pose_fixes: u64,
    /// Scans reported "no path".
    pub no_path_scans: u64,
    /// Scan received → pose fix published, median (ms).
    pub scan_to_pose_fix_p50_ms: Option<f64>,
    /// … 99th percentile (ms).
    pub scan_to_pose_fix_p99_ms: Option<f64>,
    /// Pose fix published → applied in an rt-loop cycle, median (ms).
    pub pose_fix_to_applied_p50_ms: Option<f64>,
    /// … 99th percentile (ms).
    pub pose_fix_to_applied_p99_ms: Option<f64>,
    /// Stop commands rt-loop took (its `--timing-summary`; the run ends with one), `null` when
    /// rt-loop wrote no summary (it was killed).
    pub stop_commands: Option<u64>,
    /// Stop command stamp → the end of the cycle that wrote neutral duties, median (ms).
    pub stop_to_neutral_p50_ms: Option<f64>,
    /// … 99th percentile (ms).
    pub stop_to_neutral_p99_ms: Option<f64>,
    /// Stops taken later than by the first cycle that started after their stamp.
    pub stops_late: Option<u64>,
    /// Pose fixes used later than by the first cycle that started after their publish stamp.
    pub pose_fixes_late: Option<u64>,
    /// Child restarts.
    pub perception_restarts: u32,
    /// Times the launcher resumed a stopped or faulted rt-loop once perception was healthy.
    pub resumes: u32,
    /// The state and reason each resume ended, in order (`fault (heartbeat_lost)`, …).
    pub resume_reasons: Vec<String>,
    /// Where the children's logs are.
    pub log_dir: String,
}

impl Summary {
    /// The human-readable form.
    pub fn print_text(&self) {
        let ms = |v: Option<f64>| v.map(|v| format!("{v:.2} ms")).unwrap_or_else(|| "n/a".into());
        println!("run {}: {}", self.scenario, if self.success { "SUCCESS" } else { "FAILED" });
        if let Some(why) = &self.failure {
            println!("  why                  {why}");
        }
        println!("  map                  {}", self.map);
        println!("  outcome              {}", self.outcome);
        println!("  time                 {:.1} s", self.time_s);
        println!("  path (planned/driven) {:.2} m / {:.2} m", self.planned_path_length_m, self.driven_distance_m);
        println!(
            "  final error (true)   {:.1} mm, {:.2}° (tolerance {:.1} mm, {:.2}°)",
            self.final_position_error_m * 1000.0,
            self.final_heading_error_deg,
            self.position_tolerance_m * 1000.0,
            self.heading_tolerance_deg
        );
        println!("  min clearance        {:.3} m footprint, {:.3} m centre to walls", self.min_clearance_m, self.min_center_clearance_m);
        println!("  collisions           {}", self.collisions);
        println!("  replans / stops      {} / {} ({} too close, {} no path, {} blind)", self.replans, self.stops, self.too_close_stops, self.no_path_stops, self.blind_stops);
        println!("  lost / relocalised   {} / {}", self.lost, self.relocalisations);
        println!("  dead reckoning       {} time(s), longest {:.2} m", self.dead_reckoning_episodes, self.dead_reckoning_m_max);
        if let Some(why) = &self.no_path_reason {
            println!("  no path at the end   {why}");
        }
        let list = |v: &[String]| if v.is_empty() { String::new() } else { format!(": {}", v.join(", ")) };
        println!("  faults / resumes     {}{} / {}{}", self.faults, list(&self.fault_reasons), self.resumes, list(&self.resume_reasons));
        println!("  loop overruns        {} of {} cycles", self.loop_overruns, self.loop_cycles);
        println!("  scan → pose fix      p50 {}  p99 {}", ms(self.scan_to_pose_fix_p50_ms), ms(self.scan_to_pose_fix_p99_ms));
        println!("  pose fix → applied   p50 {}  p99 {}", ms(self.pose_fix_to_applied_p50_ms), ms(self.pose_fix_to_applied_p99_ms));
        let n = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_else(|| "n/a".into());
        println!(
            "  stop → neutral       p50 {}  p99 {} ({} stops, {} late; {} pose fixes late)",
            ms(self.stop_to_neutral_p50_ms),
            ms(self.stop_to_neutral_p99_ms),
            n(self.stop_commands),
            n(self.stops_late),
            n(self.pose_fixes_late)
        );
        println!("  logs                 {}", self.log_dir);
    }
}

/// What `robot run` takes from rt-loop's `--timing-summary` (rt-loop measures inside the cycle
/// what the launcher cannot see: the stop command's stamp to the neutral duties written).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Deserialize)]
pub struct RtTiming {
    /// Stop commands seen.
    pub stops: u64,
    /// µs.
    pub stop_to_neutral_p50_us: f64,
    /// µs.
    pub stop_to_neutral_p99_us: f64,
    /// Stops taken late.
    pub stops_late: u64,
    /// Pose fixes taken late.
    pub pose_fixes_late: u64,
}

impl RtTiming {
    /// Reads rt-loop's summary; `None` (with a warning naming the file) when absent or bad.
    pub fn read(path: &std::path::Path) -> Option<RtTiming> {
        let text = std::fs::read_to_string(path).map_err(|e| tracing::warn!("{}: {e}", path.display())).ok()?;
        serde_json::from_str(&text).map_err(|e| tracing::warn!("{}: {e}", path.display())).ok()
    }

    /// Fills the summary's stop fields (p50/p99 only when there was a stop).
    pub fn fill(timing: Option<RtTiming>, summary: &mut Summary) {
        let Some(t) = timing else { return };
        let ms = |us: f64| (t.stops > 0).then_some(us * 1e-3);
        summary.stop_commands = Some(t.stops);
        summary.stop_to_neutral_p50_ms = ms(t.stop_to_neutral_p50_us);
        summary.stop_to_neutral_p99_ms = ms(t.stop_to_neutral_p99_us);
        summary.stops_late = Some(t.stops_late);
        summary.pose_fixes_late = Some(t.pose_fixes_late);
    }
}
