//! The `sim` backend: duties published on `sim/motor` where the motor pins would be.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use shared_types::channels::MotorDuties;
use shared_types::Stamp;

use super::{OpenError, WriteError};

/// Publishes every cycle's duties.
pub struct SimMotor {
    publisher: Publisher<ipc::Service, MotorDuties, ()>,
}

impl SimMotor {
    /// Opens `sim/motor` under `prefix` (configure time).
    pub fn open(node: &Node<ipc::Service>, prefix: &str) -> Result<SimMotor, OpenError> {
        let service = shared_types::channel::open::<ipc::Service, MotorDuties>(node, prefix)
            .map_err(|e| OpenError::Channel(e.to_string()))?;
        let publisher = service.publisher_builder().create().map_err(|e| OpenError::Channel(format!("{e:?}")))?;
        Ok(SimMotor { publisher })
    }

    /// One sample. Real-time safe (a loan from shared memory, no allocation).
    pub fn write(&mut self, stamp: Stamp, seq: u64, duty_left: f64, duty_right: f64) -> Result<(), WriteError> {
        self.publisher
            .send_copy(MotorDuties { stamp, duty_left, duty_right, seq })
            .map(|_| ())
            .map_err(|_| WriteError::Publish)
    }
}
