//! `perception run`'s part of global localisation (issue 13): what goes to the search thread,
//! what its answers publish, and the per-scan step while no pose is trusted. The decisions are
//! [`Recovery`]'s; this file only does the I/O around them.

use anyhow::Result;
use perception::lidar::LidarScan;
use perception::pipeline::{NoPath, Pipeline, ScanResult};
use perception::relocalise::{Answer, Decision, Job, Mode, Recovery, Relocaliser};
use shared_types::channels::safety::NoPathReason;
use shared_types::channels::PoseFix;
use shared_types::{Pose2, Stamp};

use super::{input, Outputs};
use perception::odom_history::OdomHistory;

/// The search thread, when the map allows one (a map without walls does not: then only the
/// operator's pose can localise, and the reason was logged once at start).
pub(super) struct Global {
    pub relocaliser: Option<Relocaliser>,
    pub recovery: Recovery,
    /// The last logged refusal's kind (its first words) and when it was logged.
    last_refusal: (String, Option<std::time::Instant>),
    /// "Waiting for rt-loop" was logged.
    waiting_logged: bool,
    /// The first tracked scan since the last pose fix, and when the drought was last warned of.
    drought: (Option<Stamp>, Option<Stamp>),
}

/// Tracking that has given no pose fix for this long (s) says so: rt-loop dead-reckons on and
/// faults `pose_fix_lost` at its own timeout (1 s), and the operator must see why (issue 13
/// soak run 20: fixes stopped at 69.5 s without a word) …
const DROUGHT_WARN_S: f64 = 0.5;
/// … and again every this long (s) while it lasts, not at every scan.
const DROUGHT_REPEAT_S: f64 = 5.0;

impl Global {
    pub fn new(relocaliser: Option<Relocaliser>, recovery: Recovery) -> Global {
        Global { relocaliser, recovery, last_refusal: (String::new(), None), waiting_logged: false, drought: (None, None) }
    }

    /// A tracked scan at `scan_stamp` gave a fix, or not for the reason `miss`: a stretch
    /// without fixes longer than [`DROUGHT_WARN_S`] is warned of with the last reason, at most
    /// every [`DROUGHT_REPEAT_S`].
    pub fn tracked_scan(&mut self, scan_stamp: Stamp, fixed: bool, miss: Option<&perception::localize::Miss>) {
        if fixed {
            if let (Some(since), Some(_)) = self.drought {
                tracing::info!("pose fixes again after {:.1} s without", scan_stamp.secs_since(since));
            }
            self.drought = (None, None);
            return;
        }
        let since = *self.drought.0.get_or_insert(scan_stamp);
        let without = scan_stamp.secs_since(since);
        let due = self.drought.1.is_none_or(|warned| scan_stamp.secs_since(warned) >= DROUGHT_REPEAT_S);
        if without >= DROUGHT_WARN_S && due {
            let why = miss.map_or_else(|| "no reason given".to_string(), |m| m.to_string());
            let kind = if miss.is_some_and(|m| m.contradicts_map()) { "contradicts the map" } else { "doubtful, not counted toward LOST" };
            tracing::warn!("no pose fix for {without:.1} s while tracking; the last scan: {why} ({kind}); rt-loop dead-reckons until its pose-fix timeout");
            self.drought.1 = Some(scan_stamp);
        }
    }

    /// Hands `scan` to the search thread when it is idle and the mode wants a search (`tracked`:
    /// the pose the tracker placed it at, for the "fits better elsewhere" check).
    ///
    /// Only while rt-loop is heard (`rt_loop_heard`: its odometry came within the last moments):
    /// a reset fix is one message, and an rt-loop that subscribes after it never gets it. The
    /// launcher starts perception before rt-loop, so a fast first search used to publish the reset
    /// into the void; rt-loop then drove its model from (0, 0, 0), and the tracker took that
    /// odometry as its guess until the mismatch was flagged LOST (issue 18's depot runs, 2 of 5).
    pub fn offer(&mut self, scan: &LidarScan, hint: Option<Pose2>, tracked: Option<Pose2>, rt_loop_heard: bool) {
        let Some(relocaliser) = self.relocaliser.as_mut() else { return };
        if !relocaliser.idle() {
            return;
        }
        if !rt_loop_heard {
            if !self.waiting_logged {
                tracing::info!("global localisation waits for rt-loop (no robot/odometry yet): a reset fix must reach it");
                self.waiting_logged = true;
            }
            return;
        }
        if matches!(self.recovery.mode(), Mode::Tracking) && tracked.is_none() {
            return;
        }
        let Some(window) = self.recovery.wants_search(hint) else { return };
        let geometry = input(scan, Pose2::default(), 0).geometry;
        let ranges_m = scan.ranges().iter().map(|&mm| f64::from(mm) * 1e-3).collect();
        relocaliser.submit(Job { ranges_m, geometry, scan_stamp: scan.scan_stamp, window, tracked });
    }

    /// The search's answer, if one is ready: a reset fix is published (and a plan from it), a
    /// loss is logged; returns whether the robot was found lost.
    pub fn poll(&mut self, out: &mut Outputs, pipeline: &mut Pipeline, history: &mut OdomHistory, last_fix: &mut Option<Pose2>) -> Result<bool> {
        let Some(answer) = self.relocaliser.as_mut().and_then(Relocaliser::poll) else { return Ok(false) };
        if let (Mode::Tracking, Some((tracked, _))) = (self.recovery.mode(), answer.tracked) {
            match &answer.result {
                Ok(Ok(fix)) => tracing::debug!("check while tracking: the search claims {:?}, {:.3} m from the tracked {tracked:?}", fix.pose, fix.pose.distance_to(&tracked)),
                Ok(Err(why)) => tracing::debug!("check while tracking: {why}"),
                Err(e) => tracing::debug!("check while tracking: {e}"),
            }
        }
        let decision = self.recovery.answer(&answer);
        self.log_refusal(&answer);
        match decision {
            Decision::Keep => Ok(false),
            Decision::Lost(why) => {
                tracing::warn!("lost: {why}; relocalising globally");
                pipeline.reset_localization();
                Ok(true)
            }
            Decision::Reset { fix, scan_stamp } => {
                let Ok(Ok(global)) = &answer.result else { return Ok(false) };
                tracing::info!(
                    "global fix {fix:?} (beams agree {:.3}, {} candidates, {:.0} ms): published as a reset",
                    global.beams.agreement(),
                    global.candidates,
                    answer.elapsed_ms
                );
                out.fix_seq += 1;
                let msg = PoseFix {
                    scan_stamp,
                    scan_received_stamp: Stamp::ZERO,
                    publish_stamp: Stamp::ZERO, // stamped by send_fix
                    pose_in_map: fix,
                    rms_m: global.refined.rms_m,
                    inlier_ratio: global.refined.inlier_ratio,
                    seq: out.fix_seq,
                    degenerate: false,
                    reset: true,
                    reserved: [0; 6],
                };
                out.send_fix(msg)?;
                // Odometry so far is in the old frame: the next scans start from the fix (the
                // robot stands while it is not localised: Waiting, or Blocked by LOST).
                history.clear();
                *last_fix = Some(fix);
                match pipeline.relocalised(fix, Stamp::now()) {
                    Ok(true) => out.path(pipeline.path())?,
                    Ok(false) => {}
                    Err(e) => tracing::warn!("no plan from the global fix {fix:?}: {e}"),
                }
                Ok(false)
            }
        }
    }

    fn log_refusal(&mut self, answer: &Answer) {
        let text = match &answer.result {
            Ok(Ok(_)) => String::new(),
            Ok(Err(why)) => why.to_string(),
            Err(e) => e.clone(),
        };
        // A refusal repeats every search (~10 Hz): log a new kind at most once a second, the
        // same kind every 10 s.
        let kind: String = text.split_whitespace().take(4).collect::<Vec<_>>().join(" ");
        let since = self.last_refusal.1.map_or(f64::INFINITY, |t| t.elapsed().as_secs_f64());
        let due = if kind == self.last_refusal.0 { since > 10.0 } else { since > 1.0 };
        if due && !text.is_empty() && matches!(self.recovery.mode(), Mode::Searching { .. }) {
            tracing::warn!("global localisation: {text}");
            self.last_refusal = (kind, Some(std::time::Instant::now()));
        }
    }
}

/// The scan while no pose is trusted: the too-close verdict, and "no path: not localised"
/// when a goal is set.
pub(super) fn unposed(pipeline: &mut Pipeline, scan: &LidarScan, path_index: usize) -> ScanResult {
    let mut result = pipeline.check_only(&input(scan, Pose2::default(), path_index));
    if pipeline.goal().is_some() {
        result.no_path = true;
        result.no_path_reason = Some(NoPath { reason: NoPathReason::NotLocalized, at: None, detail: String::new() });
    }
    result
}
