//! The `sim` backend: duties for `sim/motor`, where the motor pins would be. The cycle queues
//! them; the publishing thread sends them (iceoryx2 0.10 allocates per loan, `publisher.rs`).

use shared_types::channels::MotorDuties;
use shared_types::Stamp;

use super::WriteError;
use crate::spsc::Producer;

/// Queues every cycle's duties for `sim/motor`.
pub struct SimMotor {
    duties: Producer<MotorDuties>,
}

impl SimMotor {
    /// The backend on the publishing thread's `sim/motor` ring.
    pub fn new(duties: Producer<MotorDuties>) -> SimMotor {
        SimMotor { duties }
    }

    /// Queues one sample. Real-time safe (a copy into a preallocated ring).
    pub fn write(&mut self, stamp: Stamp, seq: u64, duty_left: f64, duty_right: f64) -> Result<(), WriteError> {
        if self.duties.push(MotorDuties { stamp, duty_left, duty_right, seq }) {
            Ok(())
        } else {
            Err(WriteError::Publish)
        }
    }
}
