//! What `robot run` sees of a running system, drained from the channels every poll: rt-loop's
//! state transitions (stops and faults counted with their reasons), perception's verdicts (why
//! there is no path), the true path from sim/truth, plans and latencies.

use std::time::{Duration, Instant};

use anyhow::Result;
use shared_types::channels::{safety::flags, status::reason, Status, Truth};
use shared_types::{Pose2, RunState};
use sim::scenario::Scenario;
use sim::world::DistanceField;

use crate::link::{drain, Link};
use crate::setup::reason_name;

/// What the monitor has seen so far.
pub struct Seen {
    pub start_stamp: shared_types::Stamp,
    pub walls: DistanceField,
    pub grid_from_map: Pose2,
    pub min_center_clearance_m: f64,
    pub status: Option<Status>,
    pub truth: Option<Truth>,
    pub driven_m: f64,
    pub plan_ids: Vec<u64>,
    pub first_plan_length_m: f64,
    pub no_path_scans: u64,
    pub no_path_now: bool,
    /// Why, as perception says (`robot/safety`).
    pub no_path_why: Option<String>,
    pub last_safety: Option<(Instant, u32)>,
    /// The last (state, reason) rt-loop reported, to count transitions.
    pub last_state: Option<(RunState, u32)>,
    pub too_close_stops: u32,
    pub no_path_stops: u32,
    /// Entries into Blocked for a verdict about an old scan (reason `blind`).
    pub blind_stops: u32,
    /// Entries into Blocked because perception was lost (issue 13).
    pub lost_stops: u32,
    /// Reset pose fixes perception published (global relocalisations).
    pub relocalisations: u32,
    /// Reason of every entry into Fault.
    pub faults: Vec<String>,
    /// Dead reckoning (issue 18, `Status.flags` DEAD_RECKONING): model distance of the episode
    /// in progress (0 when none), the longest episode, and how many began.
    pub dead_reckoning_m: f64,
    pub dead_reckoning_m_max: f64,
    pub dead_reckoning_episodes: u32,
    pub scan_to_fix_ms: Vec<f64>,
    pub fix_to_applied_ms: Vec<f64>,
}

impl Seen {
    pub fn new(scenario: &Scenario) -> Seen {
        let grid = scenario.world.grid();
        Seen {
            start_stamp: shared_types::Stamp::now(),
            walls: DistanceField::new(grid),
            grid_from_map: grid.origin.inverse(),
            min_center_clearance_m: f64::INFINITY,
            status: None,
            truth: None,
            driven_m: 0.0,
            plan_ids: Vec::new(),
            first_plan_length_m: 0.0,
            no_path_scans: 0,
            no_path_now: false,
            no_path_why: None,
            last_safety: None,
            last_state: None,
            too_close_stops: 0,
            no_path_stops: 0,
            blind_stops: 0,
            lost_stops: 0,
            relocalisations: 0,
            faults: Vec::new(),
            dead_reckoning_m: 0.0,
            dead_reckoning_m_max: 0.0,
            dead_reckoning_episodes: 0,
            scan_to_fix_ms: Vec::new(),
            fix_to_applied_ms: Vec::new(),
        }
    }

    pub fn poll(&mut self, link: &Link) -> Result<()> {
        // Every status sample (not only the newest): stops and faults are counted per transition.
        drain(&link.status, |s| {
            let flagged = |st: &Status| st.flags & shared_types::channels::status::status_flags::DEAD_RECKONING != 0;
            match self.status.filter(flagged) {
                Some(prev) if flagged(s) => {
                    self.dead_reckoning_m += prev.pose_in_map.distance_to(&s.pose_in_map);
                    self.dead_reckoning_m_max = self.dead_reckoning_m_max.max(self.dead_reckoning_m);
                }
                None if flagged(s) => self.dead_reckoning_episodes += 1,
                _ => self.dead_reckoning_m = 0.0,
            }
            self.status = Some(*s);
            let Some(state) = RunState::from_u8(s.run_state) else { return };
            let now = (state, s.reason);
            if self.last_state != Some(now) {
                match now {
                    (RunState::Blocked, reason::TOO_CLOSE) => self.too_close_stops += 1,
                    (RunState::Blocked, reason::NO_PATH) => self.no_path_stops += 1,
                    (RunState::Blocked, reason::LOST) => self.lost_stops += 1,
                    (RunState::Blocked, reason::BLIND) => self.blind_stops += 1,
                    (RunState::Fault, r) if self.last_state.is_none_or(|(st, _)| st != RunState::Fault) => {
                        self.faults.push(reason_name(r).to_string());
                    }
                    _ => {}
                }
                self.last_state = Some(now);
            }
        })?;
        drain(&link.truth, |t| {
            if let Some(prev) = self.truth {
                self.driven_m += prev.pose_in_map.distance_to(&t.pose_in_map);
            }
            self.truth = Some(*t);
            let (gx, gy) = self.grid_from_map.transform_point(t.pose_in_map.x, t.pose_in_map.y);
            if let Some(c) = self.walls.clearance_at(gx, gy) {
                self.min_center_clearance_m = self.min_center_clearance_m.min(c);
            }
        })?;
        drain(&link.path, |p| {
            if !self.plan_ids.contains(&p.plan_id) {
                if self.plan_ids.is_empty() {
                    self.first_plan_length_m = p.valid_points().windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum();
                }
                self.plan_ids.push(p.plan_id);
            }
        })?;
        drain(&link.safety, |s| {
            self.last_safety = Some((Instant::now(), s.flags));
            self.no_path_now = s.flags & flags::NO_PATH != 0;
            self.no_path_why = s.no_path_text();
            self.no_path_scans += u64::from(self.no_path_now);
        })?;
        drain(&link.pose_fix, |f| {
            self.relocalisations += u32::from(f.reset);
            if !f.scan_received_stamp.is_zero() {
                self.scan_to_fix_ms.push(f.publish_stamp.secs_since(f.scan_received_stamp) * 1e3);
            }
        })?;
        drain(&link.timing, |batch| {
            for r in batch.valid_records() {
                if r.applied_pose_fix_seq != 0 && !r.pose_fix_publish_stamp.is_zero() {
                    self.fix_to_applied_ms.push(r.wake.secs_since(r.pose_fix_publish_stamp) * 1e3);
                }
            }
        })?;
        Ok(())
    }

    /// Perception's heartbeat is fresh and its last scan matched the map.
    pub fn perception_healthy(&self) -> bool {
        self.last_safety.is_some_and(|(at, f)| {
            at.elapsed() < Duration::from_millis(300) && f & flags::LIDAR_OK != 0 && f & flags::LOCALIZED != 0
        })
    }

    pub fn state(&self) -> Option<RunState> {
        self.status.and_then(|s| RunState::from_u8(s.run_state))
    }
}
