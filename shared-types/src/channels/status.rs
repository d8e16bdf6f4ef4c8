//! `robot/status`: rt-loop's state and counters for the operator and the recorder (100 Hz).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// Why rt-loop is in [`crate::RunState::Fault`] or stopped; sent as `u32` in [`Status::reason`].
pub mod reason {
    /// Nothing wrong.
    pub const NONE: u32 = 0;
    /// Perception's heartbeat (`robot/safety`) is older than the limit.
    pub const HEARTBEAT_LOST: u32 = 1;
    /// No pose fix for longer than the limit while driving.
    pub const POSE_FIX_LOST: u32 = 2;
    /// An input message was non-finite or out of range.
    pub const INVALID_INPUT: u32 = 3;
    /// The operator sent stop.
    pub const OPERATOR_STOP: u32 = 4;
    /// Too close: an object is inside the stop zone.
    pub const TOO_CLOSE: u32 = 5;
    /// The motor backend failed to write.
    pub const MOTOR_ERROR: u32 = 6;
    /// Perception has no path to the goal (room split, or the way ahead is blocked): waiting.
    pub const NO_PATH: u32 = 7;
    /// Perception says it is lost (`flags::LOST` on `robot/safety`): standing until it
    /// relocalises (issue 13).
    pub const LOST: u32 = 8;
    /// No teleop command within the deadman time while in `Manual` (issue 12).
    pub const DEADMAN: u32 = 9;
    /// Perception's newest too-close verdict is about a scan older than
    /// `[safety] verdict_max_age_s`: the way ahead is not known to be clear, so the robot stands
    /// until a fresh verdict comes (a stalled lidar or perception re-sending an old verdict).
    pub const BLIND: u32 = 10;

    /// The code as a word, for summaries, messages and the console ("unknown" for a code this
    /// build does not know).
    pub fn name(code: u32) -> &'static str {
        match code {
            NONE => "none",
            HEARTBEAT_LOST => "heartbeat_lost",
            POSE_FIX_LOST => "pose_fix_lost",
            INVALID_INPUT => "invalid_input",
            OPERATOR_STOP => "operator_stop",
            TOO_CLOSE => "too_close",
            MOTOR_ERROR => "motor_error",
            NO_PATH => "no_path",
            LOST => "lost",
            DEADMAN => "deadman",
            BLIND => "blind",
            _ => "unknown",
        }
    }
}

/// rt-loop's condition bits in [`Status::flags`].
pub mod status_flags {
    /// Driving on dead reckoning: no pose fix accepted for a while, so the speed is reduced
    /// and the distance driven since the last fix is bounded (issue 18).
    pub const DEAD_RECKONING: u8 = 1 << 0;
}

/// rt-loop's state and counters.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("robot::Status")]
pub struct Status {
    /// When this status was written.
    pub stamp: Stamp,
    /// The goal in force (valid when `has_goal`).
    pub goal: Pose2,
    /// Model pose of `base` in `map`.
    pub pose_in_map: Pose2,
    /// Duty written to the left motor, 0…1 (0.5 neutral).
    pub duty_left: f64,
    /// Duty written to the right motor, 0…1 (0.5 neutral).
    pub duty_right: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that woke after their next deadline had already passed.
    pub overruns: u64,
    /// Input messages rejected (non-finite, out of range, unknown enum values).
    pub rejected_inputs: u64,
    /// Pose fixes applied to the model.
    pub pose_fixes_applied: u64,
    /// The plan being followed (0: none).
    pub plan_id: u64,
    /// Index of the path point nearest the set point.
    pub path_index: u32,
    /// [`crate::RunState`] as `u8`.
    pub run_state: u8,
    /// A goal is known.
    pub has_goal: bool,
    /// Bits from [`status_flags`].
    pub flags: u8,
    /// Padding, zero.
    pub reserved: [u8; 1],
    /// One of [`reason`].
    pub reason: u32,
    /// Times rt-loop entered Blocked (too close).
    pub stops: u32,
}

impl Channel for Status {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/status",
        rate_hz: 100,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 16,
        // A newly started operator tool sees the state at once.
        history: 1,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
