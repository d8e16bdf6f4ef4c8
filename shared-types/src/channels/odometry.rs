//! `robot/odometry`: rt-loop's model pose every cycle (rt → perception, recorder, operator).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// The model pose (the integral of the commanded v, ω, pulled towards the laser by the dual
/// loop's correction, thesis §8) at `stamp`. Perception interpolates these at a scan's stamp
/// for its ICP initial guess (design.md, "Dead-time compensation").
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("robot::Odometry")]
pub struct Odometry {
    /// When this model pose was valid (the cycle's wake time).
    pub stamp: Stamp,
    /// Model pose of `base` in `map`.
    pub pose_in_map: Pose2,
    /// Commanded forward speed, m/s.
    pub v: f64,
    /// Commanded yaw rate, rad/s.
    pub omega: f64,
    /// Cycle counter of rt-loop.
    pub seq: u64,
    /// [`crate::RunState`] as `u8`.
    pub run_state: u8,
    /// Padding, zero.
    pub reserved: [u8; 7],
}

impl Channel for Odometry {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/odometry",
        rate_hz: 1000,
        max_publishers: 2,
        max_subscribers: 8,
        // Perception drains this each scan and keeps its own ≥ 2 s ring; 0.5 s of slack here.
        subscriber_buffer: 512,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
