//! `robot/pose_fix`: a localisation result per good scan (perception → rt).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// The pose ICP found for one scan. rt-loop compares it with its model pose *at `scan_stamp`*
/// (not at arrival), which is what makes seconds of dead time harmless (thesis §8).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("robot::PoseFix")]
pub struct PoseFix {
    /// Host time of the scan the pose belongs to (its first measured step).
    pub scan_stamp: Stamp,
    /// Host time the scan's last byte was read from the serial line (scan → fix latency =
    /// `publish_stamp − scan_received_stamp`).
    pub scan_received_stamp: Stamp,
    /// Host time the fix was published.
    pub publish_stamp: Stamp,
    /// Pose of `base` in `map` at `scan_stamp`.
    pub pose_in_map: Pose2,
    /// RMS of the final ICP correspondences, metres.
    pub rms_m: f64,
    /// Fraction of scan points with a correspondence in the final iteration, 0…1.
    pub inlier_ratio: f64,
    /// Increments by one per published fix.
    pub seq: u64,
    /// True when the match leaves one direction unconstrained (e.g. a featureless corridor).
    pub degenerate: bool,
    /// The fix replaces rt-loop's model pose outright instead of the slow P correction: a
    /// relocalisation after LOST or a global fix (issue 13).
    pub reset: bool,
    /// Padding, zero.
    pub reserved: [u8; 6],
}

impl Channel for PoseFix {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/pose_fix",
        rate_hz: 10,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 4,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
