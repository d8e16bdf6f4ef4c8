//! The whole simulated robot, stepped in lockstep: plant + world + truth + pose history. The
//! real-time process steps it by the wall clock; in-process tests step it by hand with made-up
//! stamps (`start + t`), which makes runs exactly repeatable.

use std::sync::Arc;

use shared_types::channels::Truth;
use shared_types::{Pose2, Stamp};

use crate::history::{self, PoseHistory};
use crate::lidar::{LidarModel, STEPS, STEP_TIME_S};
use crate::plant::{Plant, PlantState};
use crate::scenario::Scenario;
use crate::truth::TruthTracker;
use crate::world::World;

/// Ground truth is evaluated at this period of scenario time (s): `sim/truth`'s 100 Hz.
pub const TRUTH_PERIOD_S: f64 = 0.01;

/// Plant, world, truth and history of one run.
#[derive(Debug)]
pub struct Simulation {
    world: Arc<World>,
    plant: Plant,
    tracker: TruthTracker,
    history: PoseHistory,
    start: Stamp,
    next_truth_t: f64,
    base_from_laser: Pose2,
    faults: crate::faults::Schedule,
    /// Path length the true robot's centre has driven (m), for `[[faults]] after_m`.
    driven_m: f64,
}

impl Simulation {
    /// A run of `scenario` whose scenario time 0 is host time `start`.
    pub fn new(scenario: &Scenario, start: Stamp) -> Simulation {
        let plant = Plant::new(&scenario.robot, &scenario.file.plant, scenario.start(), scenario.file.seed);
        let history = PoseHistory::new();
        history.push(start, scenario.start());
        let world = Arc::new(scenario.world.clone());
        let mut tracker = TruthTracker::new();
        tracker.update(&world, scenario.start(), 0.0, start);
        Simulation { world, plant, tracker, history, start, next_truth_t: TRUTH_PERIOD_S, base_from_laser: scenario.robot.laser.base_from_laser(), faults: crate::faults::Schedule::new(&scenario.file.faults), driven_m: 0.0 }
    }

    /// Writes duties to the plant's pins.
    pub fn command(&mut self, duty_left: f64, duty_right: f64) {
        self.plant.command(duty_left, duty_right);
    }

    /// Advances by `dt` (s): plant, history, and the truth check when its period is due.
    pub fn step(&mut self, dt: f64) {
        let before = self.plant.state().pose;
        self.plant.step(dt);
        self.driven_m += self.plant.state().pose.distance_to(&before);
        if let Some(kidnap) = self.faults.due(self.plant.state().t, self.driven_m) {
            let from = self.plant.state().pose;
            let to = kidnap.moved(from);
            self.plant.teleport(to);
            tracing::info!("kidnap at t = {:.3} s, {:.3} m driven: {from:?} → {to:?} ({:?} frame)", self.plant.state().t, self.driven_m, kidnap.frame);
        }
        let s = self.plant.state();
        let stamp = self.stamp_at(s.t);
        self.history.push(stamp, s.pose);
        if s.t >= self.next_truth_t {
            self.tracker.update(&self.world, s.pose, s.t, stamp);
            while self.next_truth_t <= s.t {
                self.next_truth_t += TRUTH_PERIOD_S;
            }
        }
    }

    /// Host time of scenario time `t`.
    pub fn stamp_at(&self, t: f64) -> Stamp {
        self.start.add_secs_f64(t)
    }

    /// Host time of scenario time 0.
    pub fn start_stamp(&self) -> Stamp {
        self.start
    }

    /// The plant's state.
    pub fn state(&self) -> PlantState {
        self.plant.state()
    }

    /// The truth message now.
    pub fn truth(&self) -> Truth {
        let s = self.plant.state();
        self.tracker.message(&s, self.stamp_at(s.t))
    }

    /// The truth tracker (contacts with time and place).
    pub fn tracker(&self) -> &TruthTracker {
        &self.tracker
    }

    /// The world (shared with lidar sources).
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// The pose history (shared with lidar sources).
    pub fn history(&self) -> &PoseHistory {
        &self.history
    }

    /// Where the laser sits on the robot.
    pub fn base_from_laser(&self) -> Pose2 {
        self.base_from_laser
    }

    /// Casts one sweep whose step 0 is at host time `scan_start`, each step from the pose the
    /// history holds for its time (for lockstep tests: step the plant past the sweep first).
    pub fn scan(&self, model: &mut LidarModel, scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) {
        let mut entries = Vec::new();
        let end = scan_start.add_secs_f64(STEPS as f64 * STEP_TIME_S);
        self.history.copy_span(scan_start, end, &mut entries);
        sweep_from_history(&self.world, model, &entries, self.start, self.base_from_laser, scan_start, ranges_mm);
    }
}

/// One sweep cast from history `entries` (host stamps), scenario time 0 at `start`.
pub fn sweep_from_history(
    world: &World,
    model: &mut LidarModel,
    entries: &[(Stamp, Pose2)],
    start: Stamp,
    base_from_laser: Pose2,
    scan_start: Stamp,
    ranges_mm: &mut [u16; STEPS],
) {
    model.sweep(world, |step| {
        let stamp = scan_start.add_secs_f64(step as f64 * STEP_TIME_S);
        let base = history::interpolate(entries, stamp).unwrap_or_default();
        (base.compose(&base_from_laser), stamp.secs_since(start))
    }, ranges_mm);
}
