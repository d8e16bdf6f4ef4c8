//! The world raycast as the emulator's range source: each step cast from the true laser pose at
//! that step's host time, from the plant's pose history. The emulator asks at the start of a
//! sweep; like the real sensor, whose data leave it only after the sweep, the source waits until
//! the plant has stepped past the sweep's last measured step (bounded), then casts.

use std::sync::Arc;
use std::time::Duration;

use shared_types::{Pose2, Stamp};

use crate::emulator::RangeSource;
use crate::history::PoseHistory;
use crate::lidar::{LidarModel, LAST_STEP, STEPS, STEP_TIME_S};
use crate::simulation::{sweep_from_history, Simulation};
use crate::world::World;

/// Longest wait for the plant to reach a sweep's end before casting with the newest pose.
const MAX_WAIT: Duration = Duration::from_millis(200);

/// Scans of the simulated world for the SCIP emulator.
#[derive(Debug)]
pub struct WorldSource {
    world: Arc<World>,
    history: PoseHistory,
    model: LidarModel,
    start: Stamp,
    base_from_laser: Pose2,
    entries: Vec<(Stamp, Pose2)>,
}

impl WorldSource {
    /// A source over `simulation`'s world and history.
    pub fn new(simulation: &Simulation, model: LidarModel) -> WorldSource {
        WorldSource {
            world: Arc::clone(simulation.world()),
            history: simulation.history().clone(),
            model,
            start: simulation.start_stamp(),
            base_from_laser: simulation.base_from_laser(),
            entries: Vec::with_capacity(crate::history::CAPACITY),
        }
    }
}

impl RangeSource for WorldSource {
    fn fill(&mut self, scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool {
        let last = scan_start.add_secs_f64(LAST_STEP as f64 * STEP_TIME_S);
        let deadline = Stamp::now().add_nanos(MAX_WAIT.as_nanos() as u64);
        while self.history.latest_stamp() < last && Stamp::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let end = scan_start.add_secs_f64(STEPS as f64 * STEP_TIME_S);
        self.history.copy_span(scan_start, end, &mut self.entries);
        sweep_from_history(&self.world, &mut self.model, &self.entries, self.start, self.base_from_laser, scan_start, ranges_mm);
        true
    }
}
