//! `sim/motor`: the PWM duties where the motor pins would be (rt → sim, 1 kHz).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Stamp};

/// PWM duties as written to the pins: 0.5 = standstill, below 0.5 forward, 0 = full forward at
/// n_max (thesis §2). rt-loop's `sim` motor backend publishes this; the simulator's plant reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("sim::MotorDuties")]
pub struct MotorDuties {
    /// When the duties were written.
    pub stamp: Stamp,
    /// Left wheel duty, 0…1.
    pub duty_left: f64,
    /// Right wheel duty, 0…1.
    pub duty_right: f64,
    /// Cycle counter of the writer.
    pub seq: u64,
}

impl MotorDuties {
    /// Both wheels at standstill.
    pub const NEUTRAL: f64 = 0.5;
}

impl Channel for MotorDuties {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "sim/motor",
        rate_hz: 1000,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 8,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
