//! `robot/command`: the operator's commands (operator → rt, perception).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Pose2, Stamp};

/// What a [`Command`] asks for; sent as a `u32` in [`Command::kind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Start (or resume) driving the path.
    Start = 1,
    /// Stop: duties neutral, stay stopped until the next start.
    Stop = 2,
    /// A new goal in `pose` (θ = θ_end); perception replans at once.
    SetGoal = 3,
    /// The operator's approximate initial pose in `pose` (thesis §8).
    SetInitialPose = 4,
    /// Leave the fault state (after the cause is gone).
    Reset = 5,
    /// Drive by hand: `linear_mps`/`angular_radps` (issue 12). Enters `Manual` from Waiting,
    /// Done or a stop; rt-loop's deadman neutralises when these stop coming.
    Teleop = 6,
}

impl CommandKind {
    /// Reads a kind sent as a `u32`; `None` for a value no kind has.
    pub fn from_u32(value: u32) -> Option<CommandKind> {
        Some(match value {
            1 => CommandKind::Start,
            2 => CommandKind::Stop,
            3 => CommandKind::SetGoal,
            4 => CommandKind::SetInitialPose,
            5 => CommandKind::Reset,
            6 => CommandKind::Teleop,
            _ => return None,
        })
    }
}

/// One operator command.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("robot::Command")]
pub struct Command {
    /// When the operator sent it.
    pub stamp: Stamp,
    /// Goal or initial pose in `map`, for the kinds that carry one.
    pub pose_in_map: Pose2,
    /// Increments per command from one sender.
    pub seq: u64,
    /// [`CommandKind`] as `u32`.
    pub kind: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// [`CommandKind::Teleop`]: forward speed of `base`, m/s (REP 103: +x forward); else 0.
    pub linear_mps: f64,
    /// [`CommandKind::Teleop`]: yaw rate, rad/s (counter-clockwise positive); else 0.
    pub angular_radps: f64,
}

impl Command {
    /// A command of `kind` now.
    pub fn new(kind: CommandKind, pose_in_map: Pose2, seq: u64) -> Command {
        Command { stamp: Stamp::now(), pose_in_map, seq, kind: kind as u32, ..Default::default() }
    }

    /// A teleop command now: drive at `linear_mps` and `angular_radps` (issue 12).
    pub fn teleop(linear_mps: f64, angular_radps: f64, seq: u64) -> Command {
        Command {
            stamp: Stamp::now(),
            seq,
            kind: CommandKind::Teleop as u32,
            linear_mps,
            angular_radps,
            ..Default::default()
        }
    }
}

impl Channel for Command {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/command",
        rate_hz: 0,
        // Several operator tools may talk to one robot.
        max_publishers: 4,
        max_subscribers: 8,
        subscriber_buffer: 16,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
