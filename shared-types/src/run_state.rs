//! The run's state machine states (thesis §9 Z1–Z5, made explicit; rt-loop owns the machine).

/// The state of a run, as rt-loop reports it on `robot/odometry` and `robot/status`.
/// Sent as a `u8`; read back with [`RunState::from_u8`], which rejects unknown values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RunState {
    /// Z1: waiting for a path and the operator's start.
    Waiting = 0,
    /// Turning on the spot towards θ_begin (thesis §8 phase 1).
    Aligning = 1,
    /// Z2: following the timed path.
    Following = 2,
    /// Z3: something is too close; duties neutral until it clears.
    Blocked = 3,
    /// Turning on the spot to θ_end at the goal (thesis §8 phase 3).
    FinalTurn = 4,
    /// Z5: goal reached, duties neutral.
    Done = 5,
    /// Stale or invalid inputs, perception lost: duties neutral until reset.
    Fault = 6,
    /// Driven by hand with teleop commands (issue 12); deadman and too-close stops apply.
    Manual = 7,
}

impl RunState {
    /// Reads a state sent as a `u8`; `None` for a value no state has.
    pub fn from_u8(value: u8) -> Option<RunState> {
        Some(match value {
            0 => RunState::Waiting,
            1 => RunState::Aligning,
            2 => RunState::Following,
            3 => RunState::Blocked,
            4 => RunState::FinalTurn,
            5 => RunState::Done,
            6 => RunState::Fault,
            7 => RunState::Manual,
            _ => return None,
        })
    }

    /// Lower-case name for logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            RunState::Waiting => "waiting",
            RunState::Aligning => "aligning",
            RunState::Following => "following",
            RunState::Blocked => "blocked",
            RunState::FinalTurn => "final_turn",
            RunState::Done => "done",
            RunState::Fault => "fault",
            RunState::Manual => "manual",
        }
    }

    /// True while the motors may be driven.
    pub fn is_moving(self) -> bool {
        matches!(self, RunState::Aligning | RunState::Following | RunState::FinalTurn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn u8_round_trip_and_rejects_unknown() {
        for v in 0..=7u8 {
            assert_eq!(RunState::from_u8(v).map(|s| s as u8), Some(v));
        }
        assert_eq!(RunState::from_u8(8), None);
    }
}
