//! Ground truth for `sim/truth`: clearance of the footprint, contacts counted once each with
//! their time and place, the smallest clearance so far.

use shared_types::channels::Truth;
use shared_types::{Pose2, Stamp};

use crate::plant::PlantState;
use crate::world::World;

/// One contact of the footprint with a wall or obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Scenario time it began (s).
    pub t: f64,
    /// Host time it began.
    pub stamp: Stamp,
    /// Pose of `base` when it began.
    pub pose: Pose2,
}

/// Accumulates contacts and clearance over a run.
#[derive(Debug, Clone, Default)]
pub struct TruthTracker {
    in_contact: bool,
    collisions: u32,
    last_contact: Option<Contact>,
    min_clearance_m: f64,
    clearance_m: f64,
}

impl TruthTracker {
    /// Nothing seen yet.
    pub fn new() -> TruthTracker {
        TruthTracker { min_clearance_m: f64::INFINITY, clearance_m: f64::INFINITY, ..TruthTracker::default() }
    }

    /// Checks the footprint at `pose`, scenario time `t`, host time `stamp`.
    pub fn update(&mut self, world: &World, pose: Pose2, t: f64, stamp: Stamp) {
        self.clearance_m = world.clearance(pose, t);
        self.min_clearance_m = self.min_clearance_m.min(self.clearance_m);
        let touching = self.clearance_m <= 0.0;
        if touching && !self.in_contact {
            self.collisions += 1;
            self.last_contact = Some(Contact { t, stamp, pose });
        }
        self.in_contact = touching;
    }

    /// Contacts so far.
    pub fn collisions(&self) -> u32 {
        self.collisions
    }

    /// The latest contact.
    pub fn last_contact(&self) -> Option<Contact> {
        self.last_contact
    }

    /// Clearance at the last update (m).
    pub fn clearance_m(&self) -> f64 {
        self.clearance_m
    }

    /// The `sim/truth` message for plant state `s` at host time `stamp`.
    pub fn message(&self, s: &PlantState, stamp: Stamp) -> Truth {
        let finite = |v: f64| if v.is_finite() { v } else { f64::MAX };
        Truth {
            stamp,
            pose_in_map: s.pose,
            v: s.v,
            omega: s.omega,
            clearance_m: finite(self.clearance_m),
            min_clearance_m: finite(self.min_clearance_m),
            collisions: self.collisions,
            reserved: 0,
            last_collision_stamp: self.last_contact.map_or(Stamp::ZERO, |c| c.stamp),
            last_collision_pose: self.last_contact.map_or(Pose2::default(), |c| c.pose),
            scenario_time_s: s.t,
            duty_left: s.duties.0,
            duty_right: s.duties.1,
        }
    }
}
