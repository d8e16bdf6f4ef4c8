//! Global relocalisation beside the per-scan pipeline (issue 13): the whole-map search
//! ([`crate::global`], 50–120 ms a scan) runs on a thread of its own, so the pipeline keeps its
//! scan rate and the `robot/safety` heartbeat never waits for it. The process hands it the newest
//! scan whenever it is idle and takes the answer when it is ready ([`Relocaliser`]); what the
//! answers mean for the run — not localised yet, tracking, lost, confirming a fix — is the plain
//! state machine [`Recovery`], tested without threads or clocks.

use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::time::Instant;

use shared_types::channels::safety::flags;
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

use crate::correlative::SearchWindow;
use crate::global::{separation, BeamCheck, GlobalError, GlobalFix, GlobalLocalizer, NotLocalized};
use crate::localize::ScanGeometry;

/// An operator's pose narrows the search to this far around it (m) …
pub const HINT_RADIUS_M: f64 = 1.0;
/// … and this much heading either side (rad).
pub const HINT_ANGLE_RAD: f64 = 0.8;

/// One scan for the search thread.
#[derive(Debug, Clone)]
pub struct Job {
    /// Ranges (m, raw: error codes kept, as the sensor sent them × 10⁻³).
    pub ranges_m: Vec<f64>,
    /// Their beam angles.
    pub geometry: ScanGeometry,
    /// The scan's stamp: the answer's pose is valid then.
    pub scan_stamp: Stamp,
    /// Search only here (an operator's hint); `None`: the whole map.
    pub window: Option<SearchWindow>,
    /// The pose the tracker placed this scan at, to compare with the search's (the "fits much
    /// better somewhere else" check while driving).
    pub tracked: Option<Pose2>,
}

/// What the search thread found for one [`Job`].
#[derive(Debug, Clone)]
pub struct Answer {
    /// The job's scan stamp.
    pub scan_stamp: Stamp,
    /// The fix, or why there is none; `Err(text)` when the scan could not be used at all.
    pub result: Result<Result<GlobalFix, NotLocalized>, String>,
    /// The job's tracked pose with its beams against the map.
    pub tracked: Option<(Pose2, BeamCheck)>,
    /// The search's [`crate::global::GlobalParams::ambiguity_sigmas`].
    pub sigmas: f64,
    /// Wall time of the search (ms).
    pub elapsed_ms: f64,
}

/// The search thread and its two one-deep channels.
#[derive(Debug)]
pub struct Relocaliser {
    jobs: SyncSender<Job>,
    answers: Receiver<Answer>,
    busy: bool,
}

impl Relocaliser {
    /// Starts the thread with `global` (built once per map: its pyramids are the slow part).
    pub fn spawn(mut global: GlobalLocalizer) -> std::io::Result<Relocaliser> {
        let (jobs, job_rx) = sync_channel::<Job>(1);
        let (answer_tx, answers) = channel();
        std::thread::Builder::new().name("relocalise".into()).spawn(move || {
            // Ends when the process drops its `Relocaliser` (the job sender).
            for job in job_rx {
                let started = Instant::now();
                let outcome = match &job.window {
                    Some(window) => global.localize_in(&job.ranges_m, &job.geometry, window),
                    None => global.localize(&job.ranges_m, &job.geometry),
                };
                let result = outcome.map(|o| o.result).map_err(|e: GlobalError| e.to_string());
                let tracked = job.tracked.map(|pose| (pose, global.beams_at(pose, &job.ranges_m, &job.geometry)));
                let answer = Answer {
                    scan_stamp: job.scan_stamp,
                    result,
                    tracked,
                    sigmas: global.params().ambiguity_sigmas,
                    elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
                };
                if answer_tx.send(answer).is_err() {
                    break;
                }
            }
        })?;
        Ok(Relocaliser { jobs, answers, busy: false })
    }

    /// No search is running: a job handed in now starts at once.
    pub fn idle(&self) -> bool {
        !self.busy
    }

    /// Hands `job` to the thread if it is idle (returns whether it took it); a busy thread keeps
    /// its search and the job is dropped: the next idle moment gets a newer scan.
    pub fn submit(&mut self, job: Job) -> bool {
        if self.busy {
            return false;
        }
        match self.jobs.try_send(job) {
            Ok(()) => {
                self.busy = true;
                true
            }
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }

    /// The answer, once the search is done (never waits).
    pub fn poll(&mut self) -> Option<Answer> {
        match self.answers.try_recv() {
            Ok(answer) => {
                self.busy = false;
                Some(answer)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.busy = false;
                None
            }
        }
    }
}

/// Where localisation stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Matching each scan from the model's guess (the per-scan pipeline).
    Tracking,
    /// No trusted pose: searching the map. `lost` when it was lost while tracking (not just
    /// never localised); `since` is the first scan the answer may come from.
    Searching {
        /// Lost while tracking (sets `flags::LOST`).
        lost: bool,
        /// Only scans stamped at or after this may relocalise.
        since: Stamp,
    },
    /// A reset fix was published; the next scan must match from it before tracking resumes.
    Confirming {
        /// The fix.
        fix: Pose2,
        /// Came from a lost state (LOST stays set until confirmed).
        lost: bool,
    },
}

/// What the process should do after an answer or a tracked scan.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Nothing changes.
    Keep,
    /// Publish this fix with `reset = true` (valid at `scan_stamp`) and replan from it.
    Reset {
        /// The fix.
        fix: Pose2,
        /// Its scan's stamp.
        scan_stamp: Stamp,
    },
    /// The robot is lost: stop tracking, search.
    Lost(String),
}

/// What one tracked scan said about the pose, for the LOST rule (issue 18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tracked {
    /// It passed the quality gate: a fix.
    Fix,
    /// It missed the gate for lack of evidence (too few points, a degenerate or uncertain
    /// geometry, a nearby look-alike): it neither confirms nor contradicts the pose. rt-loop's
    /// bounded dead reckoning carries the robot over such stretches; LOST would stand it.
    Doubtful,
    /// It missed the gate because it contradicts the map at the match (residuals above the noise,
    /// too few of its points near the map): counts toward LOST.
    Contradicts,
}

impl Tracked {
    /// The verdict of a pipeline result: `fix` present, or else the kind of `miss`.
    pub fn of(fix: bool, miss: Option<&crate::localize::Miss>) -> Tracked {
        match (fix, miss) {
            (true, _) => Tracked::Fix,
            (false, Some(m)) if !m.contradicts_map() => Tracked::Doubtful,
            (false, _) => Tracked::Contradicts,
        }
    }
}

/// Tuning of [`Recovery`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryParams {
    /// This many tracked scans contradicting the map ([`Tracked::Contradicts`]) with no fix
    /// between them: lost. Doubtful scans between them neither count nor reset the count.
    pub misses_to_lost: u32,
    /// While tracking, every this many scans one goes to the search as a check.
    pub check_every: u32,
    /// A confident search pose this far from the tracked one (m) …
    pub elsewhere_m: f64,
    /// … or turned this much (rad) is "somewhere else".
    pub elsewhere_rad: f64,
    /// A missed scan whose best match placed fewer than this fraction of its points near the
    /// map, right after [`RecoveryParams::well_tracked`] good scans in a row, is lost at once:
    /// a robot tracked scan by scan cannot drift that far in 0.1 s, it was moved.
    pub lost_at_once_inliers: f64,
    /// Good scans in a row that make the track trusted for [`RecoveryParams::lost_at_once_inliers`].
    pub well_tracked: u32,
}

impl Default for RecoveryParams {
    fn default() -> RecoveryParams {
        // 3 misses = 0.3 s at 10 Hz: at the fast config's 0.225 m/s the robot has driven < 7 cm
        // on the wrong belief, and rt-loop's own 1 s pose-fix timeout has not fired yet.
        // A kidnap at speed needs more than 3 misses: a scan that fits terribly right after a good
        // track is lost at once (issue 13: neutral before 0.2 m on the wrong belief), and the
        // first miss sends the scan to the whole-map search ("fits much better elsewhere").
        // 0.35: the thesis runs' accepted scans match > 90 % of their points, the gate wants 60 %.
        RecoveryParams {
            misses_to_lost: 3,
            check_every: 20,
            elsewhere_m: 0.3,
            elsewhere_rad: 20f64.to_radians(),
            lost_at_once_inliers: 0.35,
            well_tracked: 5,
        }
    }
}

/// The localisation mode machine: tracking, lost, searching, confirming (issue 13).
#[derive(Debug, Clone)]
pub struct Recovery {
    mode: Mode,
    params: RecoveryParams,
    misses: u32,
    doubtful: u32,
    /// A doubtful scan since the last fix went to the search already.
    doubt_checked: bool,
    good_in_a_row: u32,
    scans: u32,
    ambiguous: bool,
    hinted: bool,
    /// Times the robot was found lost while tracking.
    pub lost_events: u32,
    /// Reset fixes published.
    pub relocalisations: u32,
}

impl Recovery {
    /// Not localised yet: searching from the first scan on.
    pub fn new(params: RecoveryParams) -> Recovery {
        Recovery {
            mode: Mode::Searching { lost: false, since: Stamp::ZERO },
            params,
            misses: 0,
            doubtful: 0,
            doubt_checked: false,
            good_in_a_row: 0,
            scans: 0,
            ambiguous: false,
            hinted: false,
            lost_events: 0,
            relocalisations: 0,
        }
    }

    /// The mode now.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The operator gave a pose: the per-scan pipeline tries it first (its bounded search);
    /// the global search takes over, narrowed around it, when that fails.
    pub fn operator_pose(&mut self) {
        self.mode = Mode::Tracking;
        self.misses = 0;
        self.doubtful = 0;
        self.doubt_checked = false;
        self.good_in_a_row = 0;
        self.ambiguous = false;
        self.hinted = true;
    }

    /// The pipeline's bounded search around the operator's pose found nothing: search globally
    /// (narrowed around the pose on alternate tries).
    pub fn hint_failed(&mut self, scan_stamp: Stamp) {
        if self.mode == Mode::Tracking {
            self.mode = Mode::Searching { lost: false, since: scan_stamp };
        }
    }

    /// The `robot/safety` flags this state adds: LOST, AMBIGUOUS.
    pub fn flags(&self) -> u32 {
        let lost = matches!(self.mode, Mode::Searching { lost: true, .. } | Mode::Confirming { lost: true, .. });
        let mut f = 0;
        if lost {
            f |= flags::LOST;
        }
        if self.ambiguous && matches!(self.mode, Mode::Searching { .. }) {
            f |= flags::AMBIGUOUS;
        }
        f
    }

    /// Whether this scan should go to the search (when the thread is idle), and with which
    /// window: every scan while searching (the operator's hint on alternate tries), every
    /// `check_every`-th while tracking.
    pub fn wants_search(&mut self, hint: Option<Pose2>) -> Option<Option<SearchWindow>> {
        match self.mode {
            Mode::Searching { .. } => {
                let window = hint.filter(|_| self.hinted).map(|h| SearchWindow::around(h, HINT_RADIUS_M, HINT_ANGLE_RAD));
                // A wrong hint must not hold the robot forever: alternate with the whole map.
                if hint.is_some() {
                    self.hinted = !self.hinted;
                }
                Some(window)
            }
            // A miss goes to the search at once: it may fit much better somewhere else. So does
            // the first doubtful scan after a fix (a kidnap onto open floor shows as doubt), the
            // later ones of a doubtful stretch every `check_every`-th: a search per scan would
            // take a core from the tracker and rt-loop on a 2-core robot PC for the whole stretch.
            Mode::Tracking if self.scans >= self.params.check_every || self.misses > 0 || (self.doubtful > 0 && !self.doubt_checked) => {
                self.scans = 0;
                self.doubt_checked |= self.doubtful > 0;
                Some(None)
            }
            Mode::Tracking | Mode::Confirming { .. } => None,
        }
    }

    /// A scan the pipeline matched from the tracked guess at `scan_stamp`, with its verdict;
    /// `inliers`: the fraction of its points the best match placed near the map, if ICP ran.
    pub fn tracked(&mut self, verdict: Tracked, inliers: Option<f64>, scan_stamp: Stamp) -> Decision {
        let localized = verdict == Tracked::Fix;
        match self.mode {
            Mode::Tracking => {
                self.scans += 1;
                let trusted = self.good_in_a_row >= self.params.well_tracked;
                match verdict {
                    Tracked::Fix => (self.misses, self.doubtful, self.doubt_checked) = (0, 0, false),
                    Tracked::Doubtful => self.doubtful += 1,
                    Tracked::Contradicts => self.misses += 1,
                }
                self.good_in_a_row = if localized { self.good_in_a_row.saturating_add(1) } else { 0 };
                let terrible = inliers.is_some_and(|r| r < self.params.lost_at_once_inliers);
                if !localized && trusted && terrible {
                    let fit = inliers.unwrap_or(0.0) * 1e2;
                    self.lose(scan_stamp);
                    return Decision::Lost(format!("the scan fits terribly ({fit:.0} % of its points near the map) right after a good track: moved"));
                }
                if self.misses >= self.params.misses_to_lost {
                    let why = format!("{} scans contradicted the map with no fix between them", self.misses);
                    self.lose(scan_stamp);
                    return Decision::Lost(why);
                }
                Decision::Keep
            }
            Mode::Confirming { .. } if localized => {
                self.mode = Mode::Tracking;
                self.misses = 0;
                self.doubtful = 0;
                self.doubt_checked = false;
                self.good_in_a_row = 1;
                self.scans = 0;
                Decision::Keep
            }
            Mode::Confirming { lost, .. } => {
                // The fix did not hold for the next scan: search again.
                self.mode = Mode::Searching { lost, since: scan_stamp };
                Decision::Keep
            }
            Mode::Searching { .. } => Decision::Keep,
        }
    }

    fn lose(&mut self, scan_stamp: Stamp) {
        self.mode = Mode::Searching { lost: true, since: scan_stamp };
        self.misses = 0;
        self.doubtful = 0;
        self.doubt_checked = false;
        self.good_in_a_row = 0;
        self.ambiguous = false;
        self.lost_events += 1;
    }

    /// The search's answer.
    pub fn answer(&mut self, answer: &Answer) -> Decision {
        match (self.mode, &answer.result) {
            (Mode::Searching { lost, since }, Ok(Ok(fix))) if answer.scan_stamp >= since => {
                self.mode = Mode::Confirming { fix: fix.pose, lost };
                self.ambiguous = false;
                self.relocalisations += 1;
                Decision::Reset { fix: fix.pose, scan_stamp: answer.scan_stamp }
            }
            (Mode::Searching { .. }, Ok(Err(why))) => {
                self.ambiguous = matches!(why, NotLocalized::Ambiguous { .. });
                Decision::Keep
            }
            (Mode::Tracking, Ok(Ok(fix))) => {
                // The scan fits much better somewhere else: the search is confident about a
                // distinct place, and its beams beat the tracked pose's by the ambiguity margin.
                let Some((tracked, tracked_beams)) = answer.tracked else { return Decision::Keep };
                let apart = fix.pose.distance_to(&tracked);
                let turned = wrap_angle(fix.pose.theta - tracked.theta).abs();
                let elsewhere = apart > self.params.elsewhere_m || turned > self.params.elsewhere_rad;
                let sigmas = separation(&fix.beams, &tracked_beams);
                if elsewhere && sigmas >= answer.sigmas {
                    self.lose(answer.scan_stamp);
                    return Decision::Lost(format!(
                        "the scan fits {:?} (beams agree {:.2}) {sigmas:.1}σ better than the tracked {tracked:?} (beams agree {:.2}), {apart:.2} m away",
                        fix.pose,
                        fix.beams.agreement(),
                        tracked_beams.agreement()
                    ));
                }
                Decision::Keep
            }
            _ => Decision::Keep,
        }
    }
}

#[cfg(test)]
#[path = "relocalise_tests.rs"]
mod tests;
