//! `perception replay`: the recorded scans of a run (`robot/scan` in an MCAP recording) through
//! the same [`Pipeline`] again, and every resulting pose fix compared bit for bit with the one
//! the live process published.
//!
//! Why it can be exact: the pipeline is deterministic given its inputs and its state, and the
//! recording holds both. Each `robot/scan` message carries the raw ranges, the exact beam angles
//! and the ICP guess the live process used (`guess_in_map`, which it had from odometry). The state
//! carried between scans (the previous matched scan, "localised once") is rebuilt by processing
//! every recorded scan in order and applying the operator's `SetInitialPose`/`SetGoal` where the
//! live loop did: before a scan exactly when the command was stamped before the scan was picked
//! up (`decoded_stamp + decode_ns`; the loop drains commands just before that moment). JSON
//! numbers round-trip exactly only with serde_json's `float_roundtrip` (without it, 1 in 9 recorded
//! poses and angles of two real runs parsed 1 ulp off); the shared reader (`recording`) has it.
//!
//! Global fixes (`reset` set: the whole-map search of `relocalise`, on its own thread) are not
//! re-searched: their timing is the thread's. Replay applies each where the live loop did (just
//! after it was published: the loop publishes when it picks the answer up) and counts it apart;
//! the scans after it are then matched from the same state as live. A recording with a LOST
//! event is not replayed exactly (the decision to drop tracking is the thread's too).
//!
//! Not reproduced exactly: plans. `SetGoal` plans from the last fix or the initial pose (live
//! may use a newer odometry pose) and the path index is the last `robot/status` before the scan.
//! Plans never feed back into localisation, so the fixes are unaffected.

use std::path::PathBuf;

use shared_types::channels::CommandKind;
use shared_types::config::{PerceptionConfig, RobotConfig};
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

use crate::localize::ScanGeometry;
use crate::pipeline::{Pipeline, PipelineError, ScanInput};

mod recorded;
pub use recorded::{load, RecordedCommand, RecordedFix, RecordedScan, Recording};

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording cannot be read: absent, not MCAP, damaged, or a message without the
    /// fields replay needs (the shared reader's error names the file and the place).
    #[error(transparent)]
    Read(#[from] recording::RecordingError),
    /// A topic replay cannot do without has no messages.
    #[error("{}: no `{topic}` messages: {why}", path.display())]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// What it is needed for.
        why: &'static str,
    },
    /// A config attached to the recording does not parse or validate.
    #[error("{}: attached {name}: {reason}", path.display())]
    AttachedConfig {
        /// The recording.
        path: PathBuf,
        /// The attachment's name.
        name: String,
        /// The config loader's reason.
        reason: String,
    },
    /// The map attached to the recording does not load.
    #[error("{}: attached map: {reason}", path.display())]
    AttachedMap {
        /// The recording.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The pipeline could not be built from the configs and map.
    #[error("cannot set up the scan pipeline: {0}")]
    Pipeline(#[from] PipelineError),
}


/// One scan whose fix was not reproduced bit for bit.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Mismatch {
    /// The scan's stamp, ns.
    pub scan_stamp: u64,
    /// The recorded fix (None: the live process published none).
    pub recorded: Option<Pose2>,
    /// The replayed fix (None: replay found none).
    pub replayed: Option<Pose2>,
    /// Largest |Δx|, |Δy|, |Δθ| when both exist (m or rad), else infinity.
    pub difference: f64,
}

/// The outcome of a replay.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReplayReport {
    /// Scans replayed.
    pub scans: usize,
    /// Scans before any initial pose (too-close check only, as live).
    pub scans_without_pose: usize,
    /// Scans with a recorded fix (`localized`, or a `robot/pose_fix` for them).
    pub fixes_recorded: usize,
    /// Recorded fixes replay reproduced bit for bit.
    pub fixes_reproduced: usize,
    /// Global (reset) fixes applied as recorded, not re-searched.
    pub global_fixes: usize,
    /// `robot/pose_fix` messages whose scan is not in the recording (lost by the recorder).
    pub fixes_without_scan: usize,
    /// `robot/pose_fix` and the scan's own `pose_in_map` disagree (should never happen).
    pub recorded_inconsistent: usize,
    /// Scans whose recorded guess is not the one replay's command timing implies (the first scan
    /// after an initial pose must be guessed at it); a hint when fixes mismatch.
    pub guess_inconsistent: usize,
    /// Every scan whose fix differs, in scan order.
    pub mismatches: Vec<Mismatch>,
    /// Largest difference over the mismatches (0 when there are none).
    pub max_difference: f64,
    /// Set when the file was cut short.
    pub warning: Option<String>,
}

impl ReplayReport {
    /// Every recorded fix reproduced bit for bit, no extra one, and no scan lost by the recorder
    /// (a lost scan changes the state the next scans are matched with).
    pub fn is_exact(&self) -> bool {
        self.mismatches.is_empty() && self.fixes_reproduced == self.fixes_recorded && self.recorded_inconsistent == 0 && self.fixes_without_scan == 0
    }
}

fn same_bits(a: &Pose2, b: &Pose2) -> bool {
    a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits() && a.theta.to_bits() == b.theta.to_bits()
}

fn difference(a: &Pose2, b: &Pose2) -> f64 {
    (a.x - b.x).abs().max((a.y - b.y).abs()).max(shared_types::geometry::wrap_angle(a.theta - b.theta).abs())
}

/// The live loop's state between scans that replay must follow (see `cli::run`).
struct LoopState {
    initial_pose: Option<Pose2>,
    last_fix: Option<Pose2>,
    path_index: usize,
}

fn apply_command(pipeline: &mut Pipeline, state: &mut LoopState, c: &RecordedCommand) {
    match CommandKind::from_u32(c.kind) {
        Some(CommandKind::SetInitialPose) if c.pose_in_map.is_finite() => {
            state.initial_pose = Some(c.pose_in_map);
            state.last_fix = None;
            pipeline.reset_localization();
        }
        Some(CommandKind::SetGoal) if c.pose_in_map.is_finite() => {
            let from = state.last_fix.or(state.initial_pose).unwrap_or(c.pose_in_map);
            // A goal the planner cannot reach is kept and retried per scan, as live.
            let _ = pipeline.set_goal(c.pose_in_map, from, Stamp::from_nanos(c.stamp));
        }
        _ => {}
    }
}

/// Re-runs `recording`'s scans through a fresh pipeline on `grid` with the given configs and
/// compares every pose fix with the recorded one.
pub fn replay(recording: &Recording, grid: &OccupancyGrid, config: &PerceptionConfig, robot: &RobotConfig) -> Result<ReplayReport, ReplayError> {
    let mut pipeline = Pipeline::new(grid, config, robot)?;
    let mut state = LoopState { initial_pose: None, last_fix: None, path_index: 0 };
    let mut report = ReplayReport { scans: recording.scans.len(), warning: recording.warning.clone(), ..ReplayReport::default() };
    let (mut next_command, mut next_status, mut next_fix, mut next_global) = (0, 0, 0, 0);
    for scan in &recording.scans {
        let picked = scan.picked_stamp();
        // The live loop drains commands and status just before it picks a scan up; a global
        // fix it published since is applied in time order with the commands.
        loop {
            let command = recording.commands.get(next_command).filter(|c| c.stamp <= picked);
            let global = recording.global_fixes.get(next_global).filter(|f| f.publish_stamp <= picked);
            match (command, global) {
                (Some(c), g) if g.is_none_or(|g| c.stamp <= g.publish_stamp) => {
                    apply_command(&mut pipeline, &mut state, c);
                    next_command += 1;
                }
                (_, Some(g)) => {
                    state.last_fix = Some(g.pose_in_map);
                    let _ = pipeline.relocalised(g.pose_in_map, Stamp::from_nanos(g.publish_stamp));
                    report.global_fixes += 1;
                    next_global += 1;
                }
                _ => break,
            }
        }
        while let Some(s) = recording.status.get(next_status).filter(|s| s.stamp <= picked) {
            state.path_index = s.path_index as usize;
            next_status += 1;
        }
        // Pose fix messages for scans the recording lost, then this scan's own.
        while recording.fixes.get(next_fix).is_some_and(|f| f.scan_stamp < scan.scan_stamp) {
            report.fixes_without_scan += 1;
            next_fix += 1;
        }
        let mut fix_message = None;
        while let Some(f) = recording.fixes.get(next_fix).filter(|f| f.scan_stamp == scan.scan_stamp) {
            fix_message = Some(f.pose_in_map);
            next_fix += 1;
        }
        let recorded = match (scan.localized, fix_message) {
            (true, Some(p)) if !same_bits(&p, &scan.pose_in_map) => {
                report.recorded_inconsistent += 1;
                Some(p)
            }
            (true, _) => Some(scan.pose_in_map),
            (false, Some(p)) => {
                report.recorded_inconsistent += 1;
                Some(p)
            }
            (false, None) => None,
        };
        report.fixes_recorded += usize::from(recorded.is_some());

        let input = ScanInput {
            ranges_mm: &scan.ranges_mm,
            geometry: ScanGeometry { start_angle: scan.angle_min, angle_increment: scan.angle_increment, max_range: 0.0 },
            scan_stamp: Stamp::from_nanos(scan.scan_stamp),
            guess: scan.guess_in_map,
            path_index: state.path_index,
        };
        let replayed = if state.last_fix.is_none() && state.initial_pose.is_none() {
            // No pose to match from yet: the live loop only checked "too close".
            report.scans_without_pose += 1;
            pipeline.check_only(&input);
            None
        } else {
            if let (None, Some(initial)) = (state.last_fix, state.initial_pose) {
                report.guess_inconsistent += usize::from(!same_bits(&initial, &scan.guess_in_map));
            }
            let fix = pipeline.process(&input).pose_fix;
            if fix.is_some() {
                state.last_fix = fix;
            }
            fix
        };
        match (recorded, replayed) {
            (Some(r), Some(p)) if same_bits(&r, &p) => report.fixes_reproduced += 1,
            (None, None) => {}
            (r, p) => {
                let d = match (r, p) {
                    (Some(r), Some(p)) => difference(&r, &p),
                    _ => f64::INFINITY,
                };
                report.max_difference = report.max_difference.max(d);
                report.mismatches.push(Mismatch { scan_stamp: scan.scan_stamp, recorded: r, replayed: p, difference: d });
            }
        }
    }
    report.fixes_without_scan += recording.fixes.len() - next_fix;
    Ok(report)
}
