//! The run's Moore machine (thesis §9 Z1–Z5, made explicit with the phases of thesis §8).
//! The transition table in `rt-loop/README.md` is this `match`; a unit test covers every row.
//! Real-time safe: `Copy` enums only.

use shared_types::channels::status::reason;
use shared_types::RunState;

/// What can happen to the machine in a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Operator start; `has_path` says whether a plan is loaded.
    Start {
        /// A plan is loaded.
        has_path: bool,
    },
    /// Operator stop.
    Stop,
    /// Operator reset (leave fault).
    Reset,
    /// A new plan was loaded.
    NewPlan,
    /// A new plan was loaded that continues more than 90° from the robot's heading: following
    /// it at once would drive backwards (the PD's along-track error is negative), into the
    /// sector behind the robot that the laser does not see. Soak seed 1 run 12 (session 9): a
    /// plan 170° behind, made after a box had left the ±120° view, was followed backwards to
    /// 5.7 cm from that box. So the run aligns first, turning in place under the turn zones.
    PlanBehind,
    /// The heading is within 5° of θ_begin.
    Aligned,
    /// The set point is at the end and the model within 2 cm of the goal.
    GoalReached,
    /// The heading is within 1° of θ_end.
    FinalAligned,
    /// Perception says something is inside the stop zone.
    TooClose,
    /// Perception has no path to the goal: the plan in force is blocked and no other exists
    /// (thesis §9 Z4: stop and replan; it retries every scan).
    NoPath,
    /// Perception is lost (`safety::flags::LOST`, issue 13): stand until it has relocalised.
    Lost,
    /// Perception says the stop zone is clear (and a path exists).
    Clear,
    /// The newest too-close verdict is about a scan older than `[safety] verdict_max_age_s`.
    Blind,
    /// Perception's heartbeat is older than the limit.
    HeartbeatLost,
    /// No pose fix for longer than the limit while driving.
    PoseFixLost,
    /// A message was non-finite or out of range while driving.
    InvalidInput,
    /// The motor backend failed to write.
    MotorError,
    /// A valid teleop command arrived (issue 12: drive by hand).
    Teleop,
    /// No teleop command for `[manual] deadman_s` while in Manual.
    Deadman,
}

/// The machine: state, the state to resume after Blocked, and why it last stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Machine {
    state: RunState,
    resume: RunState,
    reason: u32,
    stops: u32,
    /// This stop was (at some point) for LOST: the pose may have jumped (a reset fix), so the
    /// run resumes from the plan's point nearest the new pose.
    lost_in_stop: bool,
}

impl Default for Machine {
    fn default() -> Self {
        Machine { state: RunState::Waiting, resume: RunState::Waiting, reason: reason::NONE, stops: 0, lost_in_stop: false }
    }
}

impl Machine {
    /// The state now.
    pub fn state(&self) -> RunState {
        self.state
    }

    /// One of `status::reason` for the last stop or fault.
    pub fn reason(&self) -> u32 {
        self.reason
    }

    /// The phase a Blocked run resumes (meaningful in Blocked only).
    pub fn resume(&self) -> RunState {
        self.resume
    }

    /// Times Blocked was entered.
    pub fn stops(&self) -> u32 {
        self.stops
    }

    /// Blocked, and stood for LOST at some point of this stop (whatever stands it now).
    pub fn lost_in_stop(&self) -> bool {
        self.state == RunState::Blocked && self.lost_in_stop
    }

    /// Applies `event`; returns the new state when it changed.
    pub fn handle(&mut self, event: Event) -> Option<RunState> {
        use Event as E;
        use RunState as S;
        let driving = matches!(self.state, S::Aligning | S::Following | S::FinalTurn);
        let (next, why) = match (self.state, event) {
            (S::Waiting | S::Done | S::Manual, E::Start { has_path: true }) => (S::Aligning, reason::NONE),
            // Driving by hand: from rest (Waiting covers an operator stop and a deadman stop).
            (S::Waiting | S::Done, E::Teleop) => (S::Manual, reason::NONE),
            // The deadman ends Manual: Waiting has exactly neutral duties and no path to resume,
            // so the next teleop command re-enters Manual from a defined rest.
            (S::Manual, E::Deadman) => (S::Waiting, reason::DEADMAN),
            (S::Aligning, E::Aligned) => (S::Following, reason::NONE),
            (S::Following, E::GoalReached) => (S::FinalTurn, reason::NONE),
            (S::FinalTurn, E::FinalAligned) => (S::Done, reason::NONE),
            // A replan at the goal (new goal): drive the new path.
            (S::FinalTurn, E::NewPlan) => (S::Following, reason::NONE),
            (S::Following | S::FinalTurn, E::PlanBehind) => (S::Aligning, reason::NONE),
            // Blocked on the way: the run resumes by aligning to the new plan, not by following.
            (S::Blocked, E::PlanBehind) if matches!(self.resume, S::Following | S::FinalTurn) => {
                self.resume = S::Aligning;
                (S::Blocked, self.reason)
            }
            (_, E::TooClose | E::NoPath) if driving => {
                self.resume = self.state;
                self.stops = self.stops.saturating_add(1);
                (S::Blocked, if event == E::NoPath { reason::NO_PATH } else { reason::TOO_CLOSE })
            }
            // Lost: stand; once relocalised the plan starts from the new pose, whose heading is
            // not the old path's, so the run resumes by aligning (issue 13).
            (_, E::Lost) if driving => {
                self.resume = S::Aligning;
                (S::Blocked, reason::LOST)
            }
            (S::Blocked, E::Lost) if self.reason != reason::LOST => {
                self.resume = S::Aligning;
                (S::Blocked, reason::LOST)
            }
            // Relocalised, but something else still stands the robot: say what. The stop is the
            // same one (not counted again) and still resumes by aligning.
            (S::Blocked, E::TooClose | E::NoPath | E::Blind) if self.reason == reason::LOST => {
                let why = match event {
                    E::TooClose => reason::TOO_CLOSE,
                    E::NoPath => reason::NO_PATH,
                    _ => reason::BLIND,
                };
                (S::Blocked, why)
            }
            // Blind: stand like for an obstacle, and resume when a fresh verdict says clear.
            (_, E::Blind) if driving => {
                self.resume = self.state;
                self.stops = self.stops.saturating_add(1);
                (S::Blocked, reason::BLIND)
            }
            // By hand there is no path to resume: back to rest, as after the deadman.
            (S::Manual, E::Blind) => (S::Waiting, reason::BLIND),
            (S::Blocked, E::Clear) => (self.resume, reason::NONE),
            (S::Aligning | S::Following | S::FinalTurn | S::Blocked | S::Manual, E::Stop) => (S::Waiting, reason::OPERATOR_STOP),
            // Manual needs perception's too-close verdicts like any motion.
            (S::Aligning | S::Following | S::FinalTurn | S::Blocked | S::Manual, E::HeartbeatLost) => {
                (S::Fault, reason::HEARTBEAT_LOST)
            }
            (_, E::PoseFixLost) if driving => (S::Fault, reason::POSE_FIX_LOST),
            (S::Aligning | S::Following | S::FinalTurn | S::Blocked | S::Manual, E::InvalidInput) => {
                (S::Fault, reason::INVALID_INPUT)
            }
            (s, E::MotorError) if s != S::Fault => (S::Fault, reason::MOTOR_ERROR),
            (S::Fault, E::Reset) => (S::Waiting, reason::NONE),
            _ => return None,
        };
        if next != S::Blocked {
            self.lost_in_stop = false;
        } else if why == reason::LOST {
            self.lost_in_stop = true;
        }
        self.state = next;
        self.reason = why;
        Some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Event as E;
    use RunState as S;

    /// A machine driven into `state` through legal transitions.
    fn machine_in(state: S) -> Machine {
        let mut m = Machine::default();
        let path: &[E] = match state {
            S::Waiting => &[],
            S::Aligning => &[E::Start { has_path: true }],
            S::Following => &[E::Start { has_path: true }, E::Aligned],
            S::Blocked => &[E::Start { has_path: true }, E::Aligned, E::TooClose],
            S::FinalTurn => &[E::Start { has_path: true }, E::Aligned, E::GoalReached],
            S::Done => &[E::Start { has_path: true }, E::Aligned, E::GoalReached, E::FinalAligned],
            S::Fault => &[E::MotorError],
            S::Manual => &[E::Teleop],
        };
        for e in path {
            assert!(m.handle(*e).is_some(), "setup {e:?}");
        }
        assert_eq!(m.state(), state);
        m
    }

    /// Every row of the README's transition table: (from, event, to, reason).
    const TABLE: &[(S, E, S, u32)] = &[
        (S::Waiting, E::Start { has_path: true }, S::Aligning, reason::NONE),
        (S::Done, E::Start { has_path: true }, S::Aligning, reason::NONE),
        (S::Aligning, E::Aligned, S::Following, reason::NONE),
        (S::Following, E::GoalReached, S::FinalTurn, reason::NONE),
        (S::FinalTurn, E::FinalAligned, S::Done, reason::NONE),
        (S::FinalTurn, E::NewPlan, S::Following, reason::NONE),
        (S::Following, E::PlanBehind, S::Aligning, reason::NONE),
        (S::FinalTurn, E::PlanBehind, S::Aligning, reason::NONE),
        (S::Blocked, E::PlanBehind, S::Blocked, reason::TOO_CLOSE),
        (S::Aligning, E::TooClose, S::Blocked, reason::TOO_CLOSE),
        (S::Following, E::TooClose, S::Blocked, reason::TOO_CLOSE),
        (S::FinalTurn, E::TooClose, S::Blocked, reason::TOO_CLOSE),
        (S::Aligning, E::NoPath, S::Blocked, reason::NO_PATH),
        (S::Following, E::NoPath, S::Blocked, reason::NO_PATH),
        (S::FinalTurn, E::NoPath, S::Blocked, reason::NO_PATH),
        (S::Blocked, E::Clear, S::Following, reason::NONE),
        (S::Aligning, E::Blind, S::Blocked, reason::BLIND),
        (S::Following, E::Blind, S::Blocked, reason::BLIND),
        (S::FinalTurn, E::Blind, S::Blocked, reason::BLIND),
        (S::Manual, E::Blind, S::Waiting, reason::BLIND),
        (S::Aligning, E::Lost, S::Blocked, reason::LOST),
        (S::Following, E::Lost, S::Blocked, reason::LOST),
        (S::FinalTurn, E::Lost, S::Blocked, reason::LOST),
        (S::Blocked, E::Lost, S::Blocked, reason::LOST),
        (S::Aligning, E::Stop, S::Waiting, reason::OPERATOR_STOP),
        (S::Following, E::Stop, S::Waiting, reason::OPERATOR_STOP),
        (S::FinalTurn, E::Stop, S::Waiting, reason::OPERATOR_STOP),
        (S::Blocked, E::Stop, S::Waiting, reason::OPERATOR_STOP),
        (S::Aligning, E::HeartbeatLost, S::Fault, reason::HEARTBEAT_LOST),
        (S::Following, E::HeartbeatLost, S::Fault, reason::HEARTBEAT_LOST),
        (S::FinalTurn, E::HeartbeatLost, S::Fault, reason::HEARTBEAT_LOST),
        (S::Blocked, E::HeartbeatLost, S::Fault, reason::HEARTBEAT_LOST),
        (S::Aligning, E::PoseFixLost, S::Fault, reason::POSE_FIX_LOST),
        (S::Following, E::PoseFixLost, S::Fault, reason::POSE_FIX_LOST),
        (S::FinalTurn, E::PoseFixLost, S::Fault, reason::POSE_FIX_LOST),
        (S::Aligning, E::InvalidInput, S::Fault, reason::INVALID_INPUT),
        (S::Following, E::InvalidInput, S::Fault, reason::INVALID_INPUT),
        (S::FinalTurn, E::InvalidInput, S::Fault, reason::INVALID_INPUT),
        (S::Blocked, E::InvalidInput, S::Fault, reason::INVALID_INPUT),
        (S::Waiting, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::Aligning, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::Following, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::Blocked, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::FinalTurn, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::Done, E::MotorError, S::Fault, reason::MOTOR_ERROR),
        (S::Fault, E::Reset, S::Waiting, reason::NONE),
        (S::Waiting, E::Teleop, S::Manual, reason::NONE),
        (S::Done, E::Teleop, S::Manual, reason::NONE),
        (S::Manual, E::Deadman, S::Waiting, reason::DEADMAN),
        (S::Manual, E::Stop, S::Waiting, reason::OPERATOR_STOP),
        (S::Manual, E::Start { has_path: true }, S::Aligning, reason::NONE),
        (S::Manual, E::HeartbeatLost, S::Fault, reason::HEARTBEAT_LOST),
        (S::Manual, E::InvalidInput, S::Fault, reason::INVALID_INPUT),
        (S::Manual, E::MotorError, S::Fault, reason::MOTOR_ERROR),
    ];

    #[test]
    fn every_transition_of_the_table() {
        for &(from, event, to, why) in TABLE {
            let mut m = machine_in(from);
            assert_eq!(m.handle(event), Some(to), "{from:?} --{event:?}-->");
            assert_eq!((m.state(), m.reason()), (to, why), "{from:?} --{event:?}-->");
        }
    }

    #[test]
    fn blocked_resumes_the_phase_it_interrupted() {
        for phase in [S::Aligning, S::Following, S::FinalTurn] {
            let mut m = machine_in(phase);
            m.handle(E::TooClose);
            assert_eq!(m.handle(E::Clear), Some(phase));
        }
        let mut m = machine_in(S::Following);
        m.handle(E::TooClose);
        m.handle(E::Clear);
        m.handle(E::TooClose);
        assert_eq!(m.stops(), 2);
    }

    #[test]
    fn a_plan_behind_a_blocked_run_makes_it_resume_by_aligning() {
        let mut m = machine_in(S::Blocked);
        assert_eq!(m.handle(E::PlanBehind), Some(S::Blocked));
        assert_eq!((m.stops(), m.handle(E::Clear)), (1, Some(S::Aligning)));
        // Blocked while aligning already resumes by aligning: nothing to change.
        let mut m = machine_in(S::Aligning);
        m.handle(E::TooClose);
        assert_eq!(m.handle(E::PlanBehind), None);
    }

    #[test]
    fn lost_stands_then_resumes_by_aligning_and_is_not_a_stop() {
        for phase in [S::Aligning, S::Following, S::FinalTurn] {
            let mut m = machine_in(phase);
            assert_eq!(m.handle(E::Lost), Some(S::Blocked));
            assert_eq!(m.reason(), reason::LOST);
            assert_eq!(m.handle(E::Lost), None, "lost again while lost changes nothing");
            assert_eq!(m.handle(E::Clear), Some(S::Aligning), "after {phase:?}");
            assert_eq!(m.stops(), 0);
        }
        // Lost while blocked by something too close: still lost once that clears.
        let mut m = machine_in(S::Blocked);
        assert_eq!(m.handle(E::Lost), Some(S::Blocked));
        assert_eq!((m.reason(), m.handle(E::Clear)), (reason::LOST, Some(S::Aligning)));
    }

    /// CI stop 26: kidnapped next to a table, the robot stood for TOO_CLOSE and the LOST flag
    /// never showed (too close took precedence). Now LOST shows, and once relocalised the stop
    /// says what still stands it, resumes by aligning, and remembers it was lost.
    #[test]
    fn relocalised_but_still_blocked_says_why_and_still_resumes_by_aligning() {
        for (event, why) in [(E::TooClose, reason::TOO_CLOSE), (E::NoPath, reason::NO_PATH), (E::Blind, reason::BLIND)] {
            let mut m = machine_in(S::Following);
            m.handle(E::TooClose);
            assert!(!m.lost_in_stop());
            assert_eq!(m.handle(E::Lost), Some(S::Blocked));
            assert_eq!(m.handle(event), Some(S::Blocked), "{event:?}");
            assert_eq!((m.reason(), m.stops(), m.lost_in_stop()), (why, 1, true), "{event:?}");
            assert_eq!(m.handle(event), None, "{event:?} again changes nothing");
            assert_eq!(m.handle(E::Lost), Some(S::Blocked), "lost again after {event:?}");
            assert_eq!(m.reason(), reason::LOST);
            m.handle(event);
            assert_eq!(m.handle(E::Clear), Some(S::Aligning), "after {event:?}");
            assert!(!m.lost_in_stop(), "a new stop starts unlost");
            m.handle(E::TooClose);
            assert!(!m.lost_in_stop(), "a new stop starts unlost");
        }
    }

    #[test]
    fn every_other_pair_is_ignored() {
        let all_states = [S::Waiting, S::Aligning, S::Following, S::Blocked, S::FinalTurn, S::Done, S::Fault, S::Manual];
        let all_events = [
            E::Start { has_path: true }, E::Start { has_path: false }, E::Stop, E::Reset, E::NewPlan, E::PlanBehind, E::Aligned,
            E::GoalReached, E::FinalAligned, E::TooClose, E::NoPath, E::Lost, E::Clear, E::HeartbeatLost, E::PoseFixLost,
            E::InvalidInput, E::MotorError, E::Teleop, E::Deadman, E::Blind,
        ];
        for from in all_states {
            for event in all_events {
                let listed = TABLE.iter().any(|&(f, e, _, _)| f == from && e == event)
                    || (from == S::Blocked && event == E::Clear);
                let mut m = machine_in(from);
                let before = m;
                let changed = m.handle(event);
                assert_eq!(changed.is_some(), listed, "{from:?} --{event:?}--> {changed:?}");
                if !listed {
                    assert_eq!(m, before, "an ignored event must not touch the machine");
                }
            }
        }
    }
}
