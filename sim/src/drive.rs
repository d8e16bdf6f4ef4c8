//! `sim drive`: the thesis's encoder experiment (§3, Table 6-1). Drive straight at a constant duty,
//! set the duty to 0.5 so that the encoders report the distance once the robot has coasted to rest
//! (the lag still turns the motors by v·τ after the duty drops), and compare what the encoders say
//! with where the robot really is.

use serde::Serialize;
use shared_types::config::RobotConfig;
use shared_types::Pose2;

use crate::plant::Plant;
use crate::scenario::PlantConfig;

/// Time step of the experiment (s): the plant's 1 kHz.
const DT: f64 = 0.001;
/// Longest run (s) before giving up (a duty near 0.5 barely moves).
const MAX_TIME_S: f64 = 3600.0;

/// Result of one run, printed as JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DriveResult {
    /// Duty on both wheels.
    pub duty: f64,
    /// Distance the encoders report at rest (m).
    pub encoder_distance_m: f64,
    /// True distance along the start heading (m).
    pub true_distance_m: f64,
    /// True sideways offset, left positive (m).
    pub lateral_m: f64,
}

/// Why the run could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    /// Duty at or above 0.5 does not drive forward.
    #[error("duty {0} does not drive forward (forward duties are 0 ≤ duty < 0.5, thesis §2)")]
    NotForward(f64),
    /// Target not reached within the time limit.
    #[error("encoders reached only {reached:.3} m of {target} m within {MAX_TIME_S} s at duty {duty}")]
    TooSlow {
        /// Duty.
        duty: f64,
        /// Target (m).
        target: f64,
        /// Reached (m).
        reached: f64,
    },
}

/// Runs the experiment from rest at the origin.
pub fn drive(robot: &RobotConfig, plant: &PlantConfig, duty: f64, encoder_distance_m: f64, seed: u64) -> Result<DriveResult, DriveError> {
    if !(0.0..0.5).contains(&duty) {
        return Err(DriveError::NotForward(duty));
    }
    let mut p = Plant::new(robot, plant, Pose2::default(), seed);
    let encoder_m = |p: &Plant| {
        let s = p.state();
        0.5 * (s.pulses.0 + s.pulses.1) as f64 * p.metres_per_pulse()
    };
    // A first-order lag coasts exactly wheel speed · τ after the step to neutral.
    let coast_m = |p: &Plant| 0.5 * (p.wheel_speeds().0 + p.wheel_speeds().1) * p.time_constant_s();
    while encoder_m(&p) + coast_m(&p) < encoder_distance_m {
        if p.state().t > MAX_TIME_S {
            return Err(DriveError::TooSlow { duty, target: encoder_distance_m, reached: encoder_m(&p) });
        }
        p.command(duty, duty);
        p.step(DT);
    }
    while !p.at_rest() {
        p.command(0.5, 0.5);
        p.step(DT);
    }
    let end = p.state().pose;
    Ok(DriveResult { duty, encoder_distance_m: encoder_m(&p), true_distance_m: end.x, lateral_m: end.y })
}
