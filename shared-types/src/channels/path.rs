//! `robot/path`: the timed path per plan (perception → rt).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// Points a path can hold: a 50 m path at 1 cm spacing plus both ends (the thesis padded its
/// lookup table to 5002 points, §7). A longer path is resampled by the planner, never truncated.
pub const PATH_CAPACITY: usize = 5002;

/// One point of a timed path: where the set point is, and when (seconds from the path's start).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct PathPoint {
    /// x in `map`, metres.
    pub x: f64,
    /// y in `map`, metres.
    pub y: f64,
    /// Time from the first point, seconds; non-decreasing along the path.
    pub t: f64,
}

/// A plan: `len` points of `points` are valid. rt-loop tells a new plan by `plan_id` and switches
/// without a jump (continues from the nearest point).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("robot::TimedPath")]
pub struct TimedPath {
    /// Increments per published plan; 0 is never used.
    pub plan_id: u64,
    /// When the plan was made.
    pub stamp: Stamp,
    /// The goal the plan leads to; θ_end = `goal.theta`.
    pub goal: Pose2,
    /// Heading of the first path segment (thesis §7).
    pub theta_begin: f64,
    /// Heading to turn to at the goal.
    pub theta_end: f64,
    /// Valid points in `points`, 2…`PATH_CAPACITY`.
    pub len: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// The points; entries past `len` are ignored.
    pub points: [PathPoint; PATH_CAPACITY],
}

impl TimedPath {
    /// An empty path (len 0, id 0), for filling in place.
    pub const EMPTY: TimedPath = TimedPath {
        plan_id: 0,
        stamp: Stamp::ZERO,
        goal: Pose2::new(0.0, 0.0, 0.0),
        theta_begin: 0.0,
        theta_end: 0.0,
        len: 0,
        reserved: 0,
        points: [PathPoint { x: 0.0, y: 0.0, t: 0.0 }; PATH_CAPACITY],
    };

    /// The valid points.
    pub fn valid_points(&self) -> &[PathPoint] {
        &self.points[..(self.len as usize).min(PATH_CAPACITY)]
    }

    /// Checks what a reader must be able to rely on: 2 ≤ len ≤ capacity, a non-zero id,
    /// finite numbers, non-decreasing times. Returns the reason when it does not hold.
    pub fn check(&self) -> Result<(), &'static str> {
        let len = self.len as usize;
        if !(2..=PATH_CAPACITY).contains(&len) {
            return Err("path length out of range");
        }
        if self.plan_id == 0 {
            return Err("plan id 0");
        }
        if !(self.goal.is_finite() && self.theta_begin.is_finite() && self.theta_end.is_finite()) {
            return Err("non-finite goal or heading");
        }
        let mut last_t = f64::NEG_INFINITY;
        for p in self.valid_points() {
            if !(p.x.is_finite() && p.y.is_finite() && p.t.is_finite()) {
                return Err("non-finite path point");
            }
            if p.t < last_t {
                return Err("path times decrease");
            }
            last_t = p.t;
        }
        Ok(())
    }
}

impl Channel for TimedPath {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/path",
        rate_hz: 0,
        max_publishers: 2,
        max_subscribers: 8,
        // A path must never be lost (design.md): a buffer for bursts of replans, and history so a
        // restarted rt-loop or a late recorder receives the plan in force.
        subscriber_buffer: 4,
        history: 1,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
