//! Where the relay was when it took each input (issue #17: why some pose fixes miss the first
//! cycle after their publish). One fixed-size record per pose fix, safety verdict and command,
//! pushed into a preallocated SPSC ring the relay fills and a benchmark drains
//! (`rt-loop/examples/input_latency.rs`); when nobody drains it the ring is full and a record
//! costs two atomic loads. Never touched by the cycle.

use shared_types::Stamp;

use crate::spsc::{ring, Consumer, Producer};

/// Records kept until drained (a 30 s bench at 30 inputs per second fits).
pub const TRACE_CAPACITY: usize = 4096;

/// Which input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TracedInput {
    /// `robot/pose_fix`.
    #[default]
    PoseFix,
    /// `robot/safety`.
    Safety,
    /// `robot/command`.
    Command,
}

/// What the relay was doing when it received the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Via {
    /// Its tick before the cycle's deadline (receive + send of every channel).
    #[default]
    Tick,
    /// Woken by `robot/rt_wake`.
    Wake,
    /// Its poll window just before the cycle reads.
    Poll,
}

/// One input as the relay took it.
#[derive(Debug, Clone, Copy, Default)]
pub struct TraceRecord {
    /// Which input.
    pub input: TracedInput,
    /// Its seq.
    pub seq: u64,
    /// Its publish stamp (a command's stamp).
    pub publish: Stamp,
    /// When the relay's pass that took it began (the tick's start, the wait's return, the poll
    /// window's start).
    pub pass_start: Stamp,
    /// When it was pushed into the cycle's ring.
    pub pushed: Stamp,
    /// The cycle's next deadline at that moment.
    pub deadline: Stamp,
    /// Which pass.
    pub via: Via,
}

/// The relay's end.
pub struct Tracer {
    out: Producer<TraceRecord>,
    /// The current pass: how it began and when.
    pub pass: (Via, Stamp),
}

impl Tracer {
    /// Records `input` just pushed, in the current pass.
    pub fn record(&mut self, input: TracedInput, seq: u64, publish: Stamp, deadline: Stamp) {
        let (via, pass_start) = self.pass;
        self.out.push(TraceRecord { input, seq, publish, pass_start, pushed: Stamp::now(), deadline, via });
    }
}

/// A tracer and its reader (configure time: allocates the ring).
pub fn tracer() -> (Tracer, Consumer<TraceRecord>) {
    let (out, reader) = ring(TRACE_CAPACITY, TraceRecord::default());
    (Tracer { out, pass: (Via::Tick, Stamp::ZERO) }, reader)
}
