//! `sim dataset`: a CARMEN log of single scans at random free poses, for localisation benchmarks.
//! Each scan is an `ODOM` line (a copy of the truth), a `TRUEPOS` line (`base` in `map`) and a
//! `RAWLASER1` line (steps 44…725 from the laser at `base ∘ base_from_laser`, metres; error codes
//! as code/1000 m, as the reader expects). Pose i is taken at scenario time i·0.1 s, so scheduled
//! obstacles are where the scenario puts them at that time.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::carmen::{LaserScan, LogWriter};
use shared_types::Pose2;

use crate::lidar::{self, LidarModel, LidarModelError, FIRST_STEP, LAST_STEP, STEPS};
use crate::scenario::Scenario;

/// Attempts per pose before giving up on finding free space.
const ATTEMPTS_PER_POSE: usize = 100_000;

/// What to generate.
#[derive(Debug, Clone)]
pub struct DatasetOptions {
    /// Number of poses (scans).
    pub poses: usize,
    /// Seed of the pose draw and the range noise.
    pub seed: u64,
    /// Range noise (m); `None` = the scenario's `lidar.range_noise_m`.
    pub range_noise_m: Option<f64>,
    /// Maximum range (m); `None` = the scenario's `lidar.max_range_m`.
    pub max_range_m: Option<f64>,
}

/// Why no dataset was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    /// The lidar options are unusable.
    #[error(transparent)]
    Lidar(#[from] LidarModelError),
    /// The map has too little free space for the footprint.
    #[error("{scenario}: found no free pose for the robot footprint after {attempts} random tries (is the map mostly walls?)")]
    NoFreePose {
        /// The scenario file.
        scenario: String,
        /// Tries made.
        attempts: usize,
    },
}

/// One generated sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// `base` in `map`.
    pub pose: Pose2,
    /// Scenario time (s).
    pub t: f64,
    /// All 769 steps (mm or error codes).
    pub ranges_mm: [u16; STEPS],
}

/// Draws the poses and raycasts their scans.
pub fn generate(scenario: &Scenario, options: &DatasetOptions) -> Result<Vec<Sample>, DatasetError> {
    let lidar_cfg = &scenario.file.lidar;
    let mut model = LidarModel::new(
        options.range_noise_m.unwrap_or(lidar_cfg.range_noise_m),
        options.max_range_m.unwrap_or(lidar_cfg.max_range_m),
        options.seed.wrapping_add(1),
    )?;
    let mut rng = StdRng::seed_from_u64(options.seed);
    let world = &scenario.world;
    let grid = world.grid();
    let (w, h) = grid.size_m();
    let no_pose = || DatasetError::NoFreePose { scenario: scenario.path.display().to_string(), attempts: ATTEMPTS_PER_POSE };
    if !(w > 0.0 && h > 0.0) {
        return Err(no_pose());
    }
    let base_from_laser = scenario.robot.laser.base_from_laser();
    let mut samples = Vec::with_capacity(options.poses);
    for i in 0..options.poses {
        let t = i as f64 * lidar::SCAN_PERIOD_S;
        let mut found = None;
        for _ in 0..ATTEMPTS_PER_POSE {
            let (gx, gy) = (rng.random_range(0.0..w), rng.random_range(0.0..h));
            let (x, y) = grid.origin.transform_point(gx, gy);
            let theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let pose = Pose2::new(x, y, theta);
            if world.footprint_free(pose, t) {
                found = Some(pose);
                break;
            }
        }
        let pose = found.ok_or_else(no_pose)?;
        let map_from_laser = pose.compose(&base_from_laser);
        let mut ranges_mm = [0u16; STEPS];
        model.sweep(world, |step| (map_from_laser, t + step as f64 * lidar::STEP_TIME_S), &mut ranges_mm);
        samples.push(Sample { pose, t, ranges_mm });
    }
    Ok(samples)
}

/// The samples as CARMEN log text.
pub fn to_log(scenario: &Scenario, options: &DatasetOptions, samples: &[Sample], max_range_m: f64) -> String {
    let mount = scenario.robot.laser.base_from_laser();
    let mut log = LogWriter::new(&format!(
        "sim dataset: scenario {}, {} poses, seed {}\n\
         TRUEPOS and ODOM are `base` in `map`; RAWLASER1 is measured from base ∘ laser mount \
         (x {} m, y {} m, yaw {} rad)\n\
         ranges in metres; values below 0.020 are URG error codes (code/1000)",
        scenario.path.display(), options.poses, options.seed, mount.x, mount.y, mount.theta
    ));
    for s in samples {
        log.odom(s.pose, s.t);
        log.truepos(s.pose, s.pose, s.t);
        let ranges = s.ranges_mm[FIRST_STEP..=LAST_STEP].iter().map(|&mm| mm as f64 / 1000.0).collect();
        log.rawlaser(&LaserScan {
            start_angle: lidar::step_angle(FIRST_STEP),
            angle_increment: lidar::STEP_ANGLE,
            max_range: max_range_m,
            ranges,
            poses: None,
            timestamp: s.t,
        });
    }
    log.finish()
}
