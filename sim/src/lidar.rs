//! The URG-04LX as a ray caster (thesis §4, scip2.md): 769 steps of 2π/1024 rad, step 384 straight
//! ahead, angles counter-clockwise; steps 44…725 are the 682 measured beams; one 100 ms sweep per
//! scan with step s measured s·97.66 µs after step 0. Values are millimetres; below 20 mm they are
//! the sensor's error codes.

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use shared_types::Pose2;

use crate::world::World;

/// Steps of one scan, 0…768.
pub const STEPS: usize = 769;
/// First measured step.
pub const FIRST_STEP: usize = 44;
/// Last measured step.
pub const LAST_STEP: usize = 725;
/// The step pointing along the laser's x axis.
pub const FRONT_STEP: usize = 384;
/// Angle between steps (rad): 360°/1024.
pub const STEP_ANGLE: f64 = 2.0 * std::f64::consts::PI / 1024.0;
/// Time between steps (s): 600 rpm, 1024 steps per turn (scip2.md "Timing").
pub const STEP_TIME_S: f64 = 60.0 / (600.0 * 1024.0);
/// Time between scans (s).
pub const SCAN_PERIOD_S: f64 = 0.1;
/// Shortest range the sensor reports (DMIN, mm); smaller values are error codes.
pub const MIN_RANGE_MM: u16 = 20;
/// Error code for "no object within range" (Spec Table 3: 0, object possibly beyond 22 m).
pub const CODE_NO_RETURN: u16 = 0;
/// Error code for a target nearer than DMIN (Spec Table 3: 19, non-measurable step).
pub const CODE_TOO_NEAR: u16 = 19;

/// Beam angle of `step` in the laser frame (rad).
pub fn step_angle(step: usize) -> f64 {
    (step as f64 - FRONT_STEP as f64) * STEP_ANGLE
}

/// Range noise and limit of the simulated sensor.
#[derive(Debug, Clone)]
pub struct LidarModel {
    noise: Option<Normal<f64>>,
    max_range_m: f64,
    rng: StdRng,
}

/// A lidar configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("lidar model: {0}")]
pub struct LidarModelError(String);

impl LidarModel {
    /// A model with Gaussian range noise (standard deviation, m), a maximum range (m) and a seed.
    pub fn new(range_noise_m: f64, max_range_m: f64, seed: u64) -> Result<LidarModel, LidarModelError> {
        if !(max_range_m.is_finite() && max_range_m > 0.0) {
            return Err(LidarModelError(format!("max range must be > 0 m, got {max_range_m}")));
        }
        let noise = if range_noise_m > 0.0 {
            Some(Normal::new(0.0, range_noise_m).map_err(|e| LidarModelError(format!("range noise {range_noise_m} m: {e}")))?)
        } else if range_noise_m == 0.0 {
            None
        } else {
            return Err(LidarModelError(format!("range noise must be ≥ 0 m, got {range_noise_m}")));
        };
        Ok(LidarModel { noise, max_range_m, rng: StdRng::seed_from_u64(seed) })
    }

    /// Maximum range (m).
    pub fn max_range_m(&self) -> f64 {
        self.max_range_m
    }

    /// One step's value (mm or error code) for a beam from `map_from_laser` at scenario time `t`.
    pub fn measure(&mut self, world: &World, map_from_laser: Pose2, step: usize, t: f64) -> u16 {
        let angle = map_from_laser.theta + step_angle(step);
        match world.cast(map_from_laser.x, map_from_laser.y, angle, t, self.max_range_m) {
            None => CODE_NO_RETURN,
            Some(range) => {
                let noisy = range + self.noise.map_or(0.0, |n| n.sample(&mut self.rng));
                let mm = (noisy * 1000.0).round();
                if mm < MIN_RANGE_MM as f64 {
                    CODE_TOO_NEAR
                } else if noisy > self.max_range_m {
                    CODE_NO_RETURN
                } else {
                    mm as u16
                }
            }
        }
    }

    /// Fills one sweep. `laser_at(step)` gives the laser's pose in `map` and the scenario time at
    /// which that step is measured; steps outside 44…725 (outside the 240° field) get code 0.
    pub fn sweep(&mut self, world: &World, mut laser_at: impl FnMut(usize) -> (Pose2, f64), ranges_mm: &mut [u16; STEPS]) {
        for (step, out) in ranges_mm.iter_mut().enumerate() {
            *out = if (FIRST_STEP..=LAST_STEP).contains(&step) {
                let (pose, t) = laser_at(step);
                self.measure(world, pose, step, t)
            } else {
                CODE_NO_RETURN
            };
        }
    }
}
