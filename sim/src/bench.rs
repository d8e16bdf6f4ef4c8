//! `sim bench`: the hot paths timed (issue 4 targets: one 682-beam raycast on maps/lab ≤ 200 µs,
//! one plant step ≤ 5 µs). Prints numbers; asserts nothing (style.md: benchmarks measure).

use std::time::Instant;

use crate::dataset::{self, DatasetOptions};
use crate::lidar::{LidarModel, STEPS, STEP_TIME_S};
use crate::plant::Plant;
use crate::scenario::Scenario;

/// Timings in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BenchResult {
    /// Poses the raycast was timed at.
    pub poses: usize,
    /// Mean time of one 682-beam sweep (µs).
    pub raycast_mean_us: f64,
    /// Mean over poses of the fastest of 5 repeats (µs): the compute cost without preemption.
    pub raycast_best_of_5_us: f64,
    /// Median sweep (µs).
    pub raycast_median_us: f64,
    /// Slowest sweep (µs; on a shared machine mostly preemption).
    pub raycast_max_us: f64,
    /// Mean plant step (µs).
    pub plant_step_us: f64,
    /// Mean footprint clearance check (µs), done at 100 Hz.
    pub clearance_us: f64,
}

/// Times `poses` sweeps at random free poses of `scenario` and a million plant steps.
pub fn run(scenario: &Scenario, poses: usize) -> Result<BenchResult, crate::dataset::DatasetError> {
    let options = DatasetOptions { poses, seed: 3, range_noise_m: Some(0.0), max_range_m: None };
    let samples = dataset::generate(scenario, &options)?;
    let lidar = &scenario.file.lidar;
    let mut model = LidarModel::new(lidar.range_noise_m, lidar.max_range_m, 1).map_err(crate::dataset::DatasetError::from)?;
    let mount = scenario.robot.laser.base_from_laser();
    let mut ranges = [0u16; STEPS];
    let mut times = Vec::with_capacity(samples.len());
    let mut best_total = 0.0;
    for s in &samples {
        let laser = s.pose.compose(&mount);
        let mut best = f64::INFINITY;
        for repeat in 0..5 {
            let t0 = Instant::now();
            model.sweep(&scenario.world, |step| (laser, s.t + step as f64 * STEP_TIME_S), &mut ranges);
            let us = t0.elapsed().as_secs_f64() * 1e6;
            std::hint::black_box(&ranges);
            if repeat == 0 {
                times.push(us);
            }
            best = best.min(us);
        }
        best_total += best;
    }
    let mut plant = Plant::new(&scenario.robot, &scenario.file.plant, scenario.start(), 1);
    let steps = 1_000_000;
    let t0 = Instant::now();
    for k in 0..steps {
        if k % 1000 == 0 {
            plant.command(0.3, 0.32);
        }
        plant.step(0.001);
    }
    let plant_step_us = t0.elapsed().as_secs_f64() * 1e6 / steps as f64;
    std::hint::black_box(plant.state());
    let t0 = Instant::now();
    let mut c = 0.0;
    for s in &samples {
        c += scenario.world.clearance(s.pose, s.t);
    }
    std::hint::black_box(c);
    let clearance_us = t0.elapsed().as_secs_f64() * 1e6 / samples.len().max(1) as f64;
    let n = times.len().max(1) as f64;
    let mean = shared_types::stats::mean(&times).unwrap_or(0.0);
    let sorted = shared_types::stats::sorted(&times);
    let median = shared_types::stats::percentile_of_sorted(&sorted, 0.5).unwrap_or(0.0);
    let max = shared_types::stats::percentile_of_sorted(&sorted, 1.0).unwrap_or(0.0);
    Ok(BenchResult { poses: samples.len(), raycast_best_of_5_us: best_total / n, raycast_mean_us: mean, raycast_median_us: median, raycast_max_us: max, plant_step_us, clearance_us })
}
