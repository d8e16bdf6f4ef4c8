//! `sim/truth`: the simulator's ground truth (sim → tests, operator, 100 Hz).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// Where the robot really is, and what it has hit. Only tests and the operator read this.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("sim::Truth")]
pub struct Truth {
    /// Host time of this state.
    pub stamp: Stamp,
    /// True pose of `base` in `map`.
    pub pose_in_map: Pose2,
    /// True forward speed, m/s.
    pub v: f64,
    /// True yaw rate, rad/s.
    pub omega: f64,
    /// Distance from the footprint to the nearest wall or obstacle now, metres (0 when touching).
    pub clearance_m: f64,
    /// Smallest `clearance_m` since the scenario started.
    pub min_clearance_m: f64,
    /// Contacts of the footprint with walls or obstacles since start (counted once per contact).
    pub collisions: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// When the last contact began (zero: none).
    pub last_collision_stamp: Stamp,
    /// Where the last contact began.
    pub last_collision_pose: Pose2,
    /// Scenario time, seconds since the scenario started.
    pub scenario_time_s: f64,
    /// Duties the plant is applying now.
    pub duty_left: f64,
    /// Duties the plant is applying now.
    pub duty_right: f64,
}

impl Channel for Truth {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "sim/truth",
        rate_hz: 100,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 64,
        history: 1,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
