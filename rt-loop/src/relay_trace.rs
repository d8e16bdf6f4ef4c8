//! Where the relay was when it took each input (issue #17: why some pose fixes miss the first
//! cycle after their publish). One fixed-size record per pose fix, safety verdict and command.
//! Two sinks: a preallocated SPSC ring the relay fills and a benchmark drains
//! (`rt-loop/examples/input_latency/`; when nobody drains it the ring is full and a record costs
//! two atomic loads), or, with `RT_LOOP_RELAY_TRACE=FILE` in rt-loop's environment (off by
//! default), preallocated vectors of every record and every cycle's wake that the relay writes
//! to FILE (the report of [`crate::relay_report`]) and FILE.csv (the rows) when it stops, so a
//! real `robot run` can say what made its late fixes late. Never touched by the cycle.

use std::path::PathBuf;

use shared_types::channels::CycleRecord;
use shared_types::Stamp;

use crate::spsc::{ring, Consumer, Producer};

/// Records kept until drained (a 30 s bench at 30 inputs per second fits).
pub const TRACE_CAPACITY: usize = 4096;
/// The environment variable that turns the dump on: the report's path.
pub const DUMP_ENV: &str = "RT_LOOP_RELAY_TRACE";
/// Inputs the dump keeps (about 35 minutes of a run's ~30 inputs per second).
const DUMP_INPUTS: usize = 1 << 16;
/// Cycles the dump keeps (10 minutes at 1 kHz, 24 B each); later ones are counted, not kept.
const DUMP_CYCLES: usize = 600_000;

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
    /// Its scan poll, between a scan's start and its verdict (`relay_poll.rs`).
    Scan,
    /// The backup relay (`relay_backup.rs`, `[realtime] backup_relay_core`), woken by
    /// `robot/rt_wake`; its records reach the dump through the main relay ([`Tracer::absorb`]).
    Backup,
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
    /// When the relay's pass that took it began (the tick's start, the wait's return, the scan
    /// poll's start).
    pub pass_start: Stamp,
    /// When it was pushed into the cycle's ring.
    pub pushed: Stamp,
    /// The cycle's next deadline at that moment.
    pub deadline: Stamp,
    /// Which pass.
    pub via: Via,
}

/// One cycle's times, as the dump keeps them.
#[derive(Debug, Clone, Copy, Default)]
pub struct CycleTimes {
    /// The deadline it slept until.
    pub deadline: Stamp,
    /// When it woke.
    pub wake: Stamp,
    /// When its read → update → write ended.
    pub compute_end: Stamp,
}

/// The `RT_LOOP_RELAY_TRACE` sink.
struct Dump {
    path: PathBuf,
    inputs: Vec<TraceRecord>,
    cycles: Vec<CycleTimes>,
    /// Inputs and cycles that did not fit.
    lost: (u64, u64),
}

/// The relay's end.
pub struct Tracer {
    out: Producer<TraceRecord>,
    /// The current pass: how it began and when.
    pub pass: (Via, Stamp),
    dump: Option<Dump>,
}

impl Tracer {
    /// Records `input` just pushed, in the current pass.
    pub fn record(&mut self, input: TracedInput, seq: u64, publish: Stamp, deadline: Stamp) {
        let (via, pass_start) = self.pass;
        self.absorb(TraceRecord { input, seq, publish, pass_start, pushed: Stamp::now(), deadline, via });
    }

    /// Keeps a record made elsewhere (the backup relay's, drained from its ring by the main relay
    /// on each tick), as if recorded here.
    pub fn absorb(&mut self, rec: TraceRecord) {
        match &mut self.dump {
            // Never grows past what was reserved: the relay must not stall on a reallocation.
            Some(d) if d.inputs.len() < d.inputs.capacity() => d.inputs.push(rec),
            Some(d) => d.lost.0 += 1,
            None => {
                self.out.push(rec);
            }
        }
    }

    /// True when the dump is on (the relay then hands it the cycles' records too).
    pub fn dumping(&self) -> bool {
        self.dump.is_some()
    }

    /// Keeps the cycles of one timing batch (dump only).
    pub fn cycles(&mut self, records: &[CycleRecord]) {
        if let Some(d) = &mut self.dump {
            for c in records {
                if d.cycles.len() < d.cycles.capacity() {
                    d.cycles.push(CycleTimes { deadline: c.deadline, wake: c.wake, compute_end: c.compute_end });
                } else {
                    d.lost.1 += 1;
                }
            }
        }
    }

    /// Writes the dump's report and rows (when on); called once the relay has stopped.
    pub fn write_dump(&mut self) {
        let Some(d) = self.dump.take() else { return };
        let report = crate::relay_report::report(&d.inputs, &d.cycles);
        let mut rows = String::from("kind,input_or_deadline,seq_or_wake,publish_or_compute_end,pass_start,pushed,deadline,via\n");
        for r in &d.inputs {
            let _ = std::fmt::Write::write_fmt(
                &mut rows,
                format_args!("input,{:?},{},{},{},{},{},{:?}\n", r.input, r.seq, r.publish.nanos, r.pass_start.nanos, r.pushed.nanos, r.deadline.nanos, r.via),
            );
        }
        for c in &d.cycles {
            let _ = std::fmt::Write::write_fmt(&mut rows, format_args!("cycle,{},{},{},,,,\n", c.deadline.nanos, c.wake.nanos, c.compute_end.nanos));
        }
        let lost = format!("not kept (the dump was full): {} inputs, {} cycles\n", d.lost.0, d.lost.1);
        let csv = d.path.with_extension("csv");
        for (path, text) in [(&d.path, report + &lost), (&csv, rows)] {
            if let Err(e) = std::fs::write(path, text) {
                tracing::warn!("{DUMP_ENV}: cannot write {}: {e}", path.display());
            }
        }
        tracing::info!("relay trace written to {} and {}", d.path.display(), csv.display());
    }
}

/// A tracer whose records only go into its ring (the backup relay's: the main relay drains it
/// into its own sink, so one dump has both). Configure time.
pub fn ring_tracer(via: Via) -> (Tracer, Consumer<TraceRecord>) {
    let (out, reader) = ring(TRACE_CAPACITY, TraceRecord::default());
    (Tracer { out, pass: (via, Stamp::ZERO), dump: None }, reader)
}

/// A tracer and its reader (configure time: allocates the ring, and the dump's vectors when
/// `RT_LOOP_RELAY_TRACE` names a file).
pub fn tracer() -> (Tracer, Consumer<TraceRecord>) {
    let (out, reader) = ring(TRACE_CAPACITY, TraceRecord::default());
    let dump = std::env::var_os(DUMP_ENV).filter(|p| !p.is_empty()).map(|p| Dump {
        path: PathBuf::from(p),
        inputs: Vec::with_capacity(DUMP_INPUTS),
        cycles: Vec::with_capacity(DUMP_CYCLES),
        lost: (0, 0),
    });
    (Tracer { out, pass: (Via::Tick, Stamp::ZERO), dump }, reader)
}
