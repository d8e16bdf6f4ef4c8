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
    /// Perception believes its pose is wrong (matches keep failing, or the scan fits much
    /// better elsewhere) and is relocalising globally; rt-loop stands (issue 13).
    pub const LOST: u32 = 1 << 4;
    /// The global search found several distinct places that fit equally well and refuses to
    /// guess; it waits for a hint or a different view (issue 13).
    pub const AMBIGUOUS: u32 = 1 << 5;
    /// Perception runs without a map (mapping mode, issue 12): scans, verdicts and heartbeat
    /// only, poses from scan-to-scan matching.
    pub const MAPPING: u32 = 1 << 6;
    /// Something lies where the footprint would sweep turning in place to the left (ω > 0) by
    /// up to 0.3 rad, + the too-close margin (thesis §6 step 2 for a turn; perception's
    /// `too_close.rs`): rt-loop refuses left turns in place and tight left arcs under it;
    /// straight motion and right turns stay allowed (issue 17). Flag bits, not a new field:
    /// the message layout is unchanged.
    pub const TURN_LEFT_BLOCKED: u32 = 1 << 7;
    /// The same for turns to the right (ω < 0).
    pub const TURN_RIGHT_BLOCKED: u32 = 1 << 8;
}

/// Why the planner has no path ([`Safety::no_path_reason`]; 0 when there is one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum NoPathReason {
    /// No scan has matched the map yet: there is no start to plan from.
    NotLocalized = 1,
    /// The start (the robot's pose) lies outside the map.
    StartOffMap = 2,
    /// The start lies inside the inflated obstacles (safety distance, thesis §7).
    StartInObstacle = 3,
    /// The goal lies outside the map.
    GoalOffMap = 4,
    /// The goal lies inside an obstacle or the inflated band around one.
    GoalInObstacle = 5,
    /// The map's own free space does not connect start and goal.
    MapSplit = 6,
    /// Unknown obstacles (not on the map) close the way; [`Safety::blocked_at`] is one of them.
    BlockedByObstacles = 7,
    /// Anything else (a planner error; perception's log says which).
    Other = 8,
}

impl NoPathReason {
    /// The code carried in [`Safety::no_path_reason`].
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason of a code; `None` for 0 (a path exists) and unknown codes.
    pub fn from_code(code: u8) -> Option<NoPathReason> {
        use NoPathReason::*;
        [NotLocalized, StartOffMap, StartInObstacle, GoalOffMap, GoalInObstacle, MapSplit, BlockedByObstacles, Other]
            .into_iter()
            .find(|r| r.code() == code)
    }

    /// A short phrase for progress lines and logs.
    pub fn describe(self) -> &'static str {
        match self {
            NoPathReason::NotLocalized => "not yet localised",
            NoPathReason::StartOffMap => "start off the map",
            NoPathReason::StartInObstacle => "start inside the inflated obstacles",
            NoPathReason::GoalOffMap => "goal off the map",
            NoPathReason::GoalInObstacle => "goal inside the inflated obstacles",
            NoPathReason::MapSplit => "the map's free space does not connect start and goal",
            NoPathReason::BlockedByObstacles => "blocked by unknown obstacles",
            NoPathReason::Other => "planner error",
        }
    }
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
    /// [`NoPathReason::code`] while [`flags::NO_PATH`] is set, else 0.
    pub no_path_reason: u8,
    /// Padding, zero.
    pub reserved: [u8; 2],
    /// With [`NoPathReason::BlockedByObstacles`]: an obstacle point closing the way, `map` (m);
    /// else zero.
    pub blocked_at: [f32; 2],
    /// Padding, zero.
    pub reserved_tail: [u8; 4],
}

impl Safety {
    /// Why there is no path, when [`flags::NO_PATH`] is set and perception said why.
    pub fn no_path(&self) -> Option<NoPathReason> {
        if self.flags & flags::NO_PATH == 0 {
            return None;
        }
        NoPathReason::from_code(self.no_path_reason)
    }

    /// "no path: blocked by unknown obstacles at (1.90, 1.80) m" and the like.
    pub fn no_path_text(&self) -> Option<String> {
        let reason = self.no_path()?;
        Some(match reason {
            NoPathReason::BlockedByObstacles => {
                format!("{} at ({:.2}, {:.2}) m", reason.describe(), self.blocked_at[0], self.blocked_at[1])
            }
            other => other.describe().to_string(),
        })
    }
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
