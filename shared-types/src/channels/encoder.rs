//! `sim/encoder`: cumulative encoder pulses (sim → rt, 1 kHz, optional).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Stamp};

/// Cumulative pulse counts since start, 255 per motor turn, gear 14 (thesis §3). Like the
/// thesis's encoders they count the *commanded* motion, not what the wheels did on the floor.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("sim::EncoderCounts")]
pub struct EncoderCounts {
    /// When the counts were read.
    pub stamp: Stamp,
    /// Left wheel pulses, positive forward.
    pub left_pulses: i64,
    /// Right wheel pulses, positive forward.
    pub right_pulses: i64,
}

impl Channel for EncoderCounts {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "sim/encoder",
        rate_hz: 1000,
        max_publishers: 2,
        max_subscribers: 8,
        subscriber_buffer: 8,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
