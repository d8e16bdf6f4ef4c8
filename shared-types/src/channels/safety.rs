//! `robot/safety`: the too-close verdict of every scan, doubling as perception's heartbeat.

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Stamp};

/// Perception's state bits in [`Safety::flags`].
pub mod flags {
    /// The last scan matched the map (a pose fix was sent for it).
    pub const LOCALIZED: u32 = 1 << 0;
    /// The planner has no path to the goal (room split); the old path is kept.
    pub const NO_PATH: u32 = 1 << 1;
    /// The lidar is streaming (cleared while reconnecting).
    pub const LIDAR_OK: u32 = 1 << 2;
    /// An object lies on the path ahead and a replan is in progress or failed.
    pub const OBSTACLE_ON_PATH: u32 = 1 << 3;
}

/// Sent once per scan, good or bad. rt-loop stops when `too_close` is set and faults when no
/// heartbeat arrives within its configured limit (default 300 ms).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("robot::Safety")]
pub struct Safety {
    /// Host time of the scan this verdict is for.
    pub scan_stamp: Stamp,
    /// Host time of publishing (the heartbeat's own time).
    pub publish_stamp: Stamp,
    /// Smallest margin between a beam's range and the robot outline along it, metres
    /// (negative: inside the outline).
    pub nearest_m: f64,
    /// Beams closer than outline + margin (thesis §6 step 2).
    pub beams_inside: u32,
    /// Bits from [`flags`].
    pub flags: u32,
    /// Increments by one per scan.
    pub seq: u64,
    /// More than the configured number of beams are inside the stop zone.
    pub too_close: bool,
    /// Padding, zero.
    pub reserved: [u8; 7],
}

impl Channel for Safety {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/safety",
        rate_hz: 10,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 4,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
