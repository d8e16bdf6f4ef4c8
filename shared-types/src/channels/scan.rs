//! `robot/scan`: each scan as perception saw and used it (perception → recorder, console, replay).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// Beams a scan can hold: the URG-04LX's 769 steps (0…768), of which 682 are measured.
pub const SCAN_CAPACITY: usize = 769;

/// Raw ranges (as the sensor sent them, error codes kept), the points that went into matching,
/// the obstacle points found, and the per-scan timing (issue: recording).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("robot::ScanRecord")]
pub struct ScanRecord {
    /// Host time of the scan's first measured step.
    pub scan_stamp: Stamp,
    /// Host time the lidar line was complete and decoded.
    pub decoded_stamp: Stamp,
    /// Host time this record was published.
    pub publish_stamp: Stamp,
    /// ICP initial guess (model pose at `scan_stamp`), `base` in `map`.
    pub guess_in_map: Pose2,
    /// ICP result, `base` in `map` (equal to the guess when not localised).
    pub pose_in_map: Pose2,
    /// Angle of the first beam in the laser frame, radians.
    pub angle_min: f64,
    /// Angle between beams, radians.
    pub angle_increment: f64,
    /// Serial read complete → pipeline start (decode and hand-off to the pipeline thread), ns.
    pub decode_ns: u64,
    /// Scan filters (points, median, reduction), ns.
    pub filter_ns: u64,
    /// Obstacle filter + ICP (every candidate of the first-match search included), ns.
    pub icp_ns: u64,
    /// Replanning check (and replan when needed), ns.
    pub plan_ns: u64,
    /// Sequence number of the scan from the driver.
    pub seq: u64,
    /// The sensor's own 24-bit ms timestamp.
    pub sensor_ms: u32,
    /// Valid entries in `ranges_mm`.
    pub ranges_len: u32,
    /// Valid entries in `points`.
    pub points_len: u32,
    /// Valid entries in `obstacles`.
    pub obstacles_len: u32,
    /// ICP RMS, metres (NaN when no match was attempted).
    pub rms_m: f64,
    /// Ranges in mm, values below DMIN (20) are the sensor's error codes.
    pub ranges_mm: [u16; SCAN_CAPACITY],
    /// Padding to 8 bytes, zero.
    pub reserved: [u16; 3],
    /// Filtered scan points used for matching, in `map` after matching, metres.
    pub points: [[f32; 2]; SCAN_CAPACITY],
    /// Obstacle points (not in the map) in `map`, metres.
    pub obstacles: [[f32; 2]; SCAN_CAPACITY],
    /// ICP matched (a pose fix was published for this scan).
    pub localized: bool,
    /// Padding, zero.
    pub reserved2: [u8; 7],
}

impl ScanRecord {
    /// An empty record, for filling in place.
    pub const EMPTY: ScanRecord = ScanRecord {
        scan_stamp: Stamp::ZERO,
        decoded_stamp: Stamp::ZERO,
        publish_stamp: Stamp::ZERO,
        guess_in_map: Pose2::new(0.0, 0.0, 0.0),
        pose_in_map: Pose2::new(0.0, 0.0, 0.0),
        angle_min: 0.0,
        angle_increment: 0.0,
        decode_ns: 0,
        filter_ns: 0,
        icp_ns: 0,
        plan_ns: 0,
        seq: 0,
        sensor_ms: 0,
        ranges_len: 0,
        points_len: 0,
        obstacles_len: 0,
        rms_m: f64::NAN,
        ranges_mm: [0; SCAN_CAPACITY],
        reserved: [0; 3],
        points: [[0.0; 2]; SCAN_CAPACITY],
        obstacles: [[0.0; 2]; SCAN_CAPACITY],
        localized: false,
        reserved2: [0; 7],
    };
}

impl Channel for ScanRecord {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/scan",
        rate_hz: 10,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 32,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
