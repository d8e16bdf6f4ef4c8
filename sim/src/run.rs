//! `sim --scenario <toml>`: the simulated hardware in real time (scenario time = wall-clock time).
//! Reads `sim/motor` where the pins would be, publishes `sim/encoder` (optional) and `sim/truth`
//! (100 Hz), and serves the lidar through the SCIP emulator on a pty. One thread steps the plant at
//! absolute 1 kHz deadlines; the emulator's thread casts the scans.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::*;
use shared_types::channels::{EncoderCounts, MotorDuties, Truth};
use shared_types::{Channel, Stamp};

use crate::emulator::{Emulator, EmulatorError};
use crate::lidar::{LidarModel, LidarModelError};
use crate::scenario::Scenario;
use crate::simulation::{Simulation, TRUTH_PERIOD_S};
use crate::source::WorldSource;

pub use shared_types::stop_signal::{install as install_signal_handlers, STOP_REQUESTED};

/// Why the run could not start or had to end.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// iceoryx2 refused a node, service or port.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// The lidar model.
    #[error(transparent)]
    Lidar(#[from] LidarModelError),
    /// The emulator.
    #[error(transparent)]
    Emulator(#[from] EmulatorError),
}

/// What happened during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Scenario seconds run.
    pub duration_s: f64,
    /// Plant cycles that woke more than one period late.
    pub overruns: u64,
    /// Duty samples received.
    pub duties_received: u64,
    /// Duty samples refused (non-finite or outside 0…1).
    pub duties_refused: u64,
    /// Contacts of the footprint.
    pub collisions: u32,
    /// Scans the emulator took from the world.
    pub scans: u64,
}

fn ipc<E: core::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> RunError {
    move |e| RunError::Ipc(format!("{what}: {e:?}"))
}

/// Runs `scenario` until `stop` is set. `ready` is called with the pty symlink once the emulator
/// serves and the channels are open.
pub fn run(scenario: &Scenario, prefix: &str, stop: &AtomicBool, ready: impl FnOnce(&Path)) -> Result<RunSummary, RunError> {
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().map_err(ipc("node"))?;
    let open_err = |e: shared_types::channel::ChannelError| RunError::Ipc(e.to_string());
    let motor = shared_types::channel::open::<ipc::Service, MotorDuties>(&node, prefix).map_err(open_err)?
        .subscriber_builder().create().map_err(ipc(MotorDuties::SPEC.name))?;
    let truth = shared_types::channel::open::<ipc::Service, Truth>(&node, prefix).map_err(open_err)?
        .publisher_builder().create().map_err(ipc(Truth::SPEC.name))?;
    let encoder = if scenario.file.encoder.enabled {
        Some(shared_types::channel::open::<ipc::Service, EncoderCounts>(&node, prefix).map_err(open_err)?
            .publisher_builder().create().map_err(ipc(EncoderCounts::SPEC.name))?)
    } else {
        None
    };

    let lidar = &scenario.file.lidar;
    let model = LidarModel::new(lidar.range_noise_m, lidar.max_range_m, scenario.file.seed.wrapping_add(1))?;
    let start = Stamp::now();
    let mut sim = Simulation::new(scenario, start);
    let emulator = Emulator::start(scenario.file.emulator.clone(), Box::new(WorldSource::new(&sim, model)))?;
    ready(emulator.link_path());

    let period_ns = (1e9 / scenario.file.plant.rate_hz).round() as u64;
    let dt_max = period_ns as f64 * 1e-9;
    let truth_every = ((TRUTH_PERIOD_S * 1e9) as u64 / period_ns).max(1);
    let mut summary = RunSummary { duration_s: 0.0, overruns: 0, duties_received: 0, duties_refused: 0, collisions: 0, scans: 0 };
    let mut next = start;
    let mut cycle: u64 = 0;
    while !stop.load(Ordering::Relaxed) {
        next = next.add_nanos(period_ns);
        let ts = next.to_timespec();
        // SAFETY: `ts` is a valid timespec; an EINTR return just ends the sleep early.
        unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
        let now = Stamp::now();
        if now.nanos_since(next) > period_ns {
            summary.overruns += 1;
            next = now;
        }
        let mut latest = None;
        while let Ok(Some(sample)) = motor.receive() {
            latest = Some(*sample.payload());
        }
        if let Some(d) = latest {
            summary.duties_received += 1;
            let valid = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
            if valid(d.duty_left) && valid(d.duty_right) {
                sim.command(d.duty_left, d.duty_right);
            } else {
                summary.duties_refused += 1;
            }
        }
        // Scenario time follows the wall clock; a late wake is caught up in plant-sized steps.
        let mut behind = now.secs_since(sim.stamp_at(sim.state().t));
        while behind > 1e-9 {
            let dt = behind.min(dt_max);
            sim.step(dt);
            behind -= dt;
        }
        let state = sim.state();
        if let Some(encoder) = &encoder {
            let counts = EncoderCounts { stamp: now, left_pulses: state.pulses.0, right_pulses: state.pulses.1 };
            if let Ok(sample) = encoder.loan_uninit() {
                let _ = sample.write_payload(counts).send();
            }
        }
        if cycle.is_multiple_of(truth_every) {
            if let Ok(sample) = truth.loan_uninit() {
                let _ = sample.write_payload(sim.truth()).send();
            }
        }
        cycle += 1;
    }
    summary.duration_s = sim.state().t;
    summary.collisions = sim.tracker().collisions();
    summary.scans = emulator.stop()?.scans_measured;
    Ok(summary)
}
