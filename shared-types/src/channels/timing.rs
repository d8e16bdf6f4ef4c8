//! `robot/timing`: rt-loop's per-cycle timing records, batched (rt → recorder).

use iceoryx2::prelude::ZeroCopySend;

use crate::{Channel, ChannelSpec, Stamp};

/// Cycle records per batch: 100 cycles = one batch every 100 ms at 1 kHz.
pub const TIMING_BATCH: usize = 100;

/// What one cycle saw of time. Ages are derived by the reader (`wake − input stamp`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct CycleRecord {
    /// The absolute deadline the cycle slept until.
    pub deadline: Stamp,
    /// When it woke (wake latency = wake − deadline).
    pub wake: Stamp,
    /// When read → update → write finished (compute time = compute_end − wake).
    pub compute_end: Stamp,
    /// Scan stamp of the newest pose fix known this cycle (zero: none yet).
    pub pose_fix_scan_stamp: Stamp,
    /// Publish stamp of that pose fix.
    pub pose_fix_publish_stamp: Stamp,
    /// Scan stamp of the newest safety heartbeat known this cycle.
    pub safety_scan_stamp: Stamp,
    /// Cycle counter.
    pub cycle: u64,
    /// Sequence of the pose fix *applied in this cycle* (0: none applied this cycle).
    pub applied_pose_fix_seq: u64,
    /// Time this cycle advanced the model, trajectory and controllers by (ns): the gap since the
    /// previous cycle's wake, bounded (rt-loop `cycle::MAX_STEP_NS`).
    pub step_ns: u64,
    /// [`flags`] of this cycle.
    pub flags: u32,
    /// Padding, zero.
    pub reserved: u32,
}

/// [`CycleRecord::flags`] bits.
pub mod flags {
    /// Deadlines were skipped before this cycle (its step is longer than 1.5 periods): it
    /// advanced by the measured time, not by one period.
    pub const LONG_STEP: u32 = 1;
    /// The gap since the previous wake exceeded the bound; the step was cut to it.
    pub const STEP_BOUNDED: u32 = 2;
}

/// A batch of consecutive cycle records; `len` of `records` are valid.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("robot::TimingBatch")]
pub struct TimingBatch {
    /// Valid records.
    pub len: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Records, oldest first.
    pub records: [CycleRecord; TIMING_BATCH],
}

impl TimingBatch {
    /// An empty batch.
    pub const EMPTY: TimingBatch = TimingBatch {
        len: 0,
        reserved: 0,
        records: [CycleRecord {
            deadline: Stamp::ZERO,
            wake: Stamp::ZERO,
            compute_end: Stamp::ZERO,
            pose_fix_scan_stamp: Stamp::ZERO,
            pose_fix_publish_stamp: Stamp::ZERO,
            safety_scan_stamp: Stamp::ZERO,
            cycle: 0,
            applied_pose_fix_seq: 0,
            step_ns: 0,
            flags: 0,
            reserved: 0,
        }; TIMING_BATCH],
    };

    /// The valid records.
    pub fn valid_records(&self) -> &[CycleRecord] {
        &self.records[..(self.len as usize).min(TIMING_BATCH)]
    }
}

impl Channel for TimingBatch {
    const SPEC: ChannelSpec = ChannelSpec {
        name: "robot/timing",
        rate_hz: 10,
        max_publishers: 2,
        max_subscribers: 4,
        // The recorder may fall behind by a few seconds without losing records.
        subscriber_buffer: 64,
        history: 0,
        subscriber_max_borrowed: 2,
        max_nodes: 16,
    };
}
