//! The relay thread: the only place iceoryx2 runs. It moves received inputs into SPSC rings for
//! the cycle and sends what the cycle queued. iceoryx2 0.10 allocates an `Rc` per loaned sample
//! and opens shared-memory files when a peer (re)connects, so neither may happen on the
//! real-time thread (README, "Real-time structure").
//!
//! When it runs (issue #17: an input must be used by the first cycle that starts after it was
//! published): it waits (`ppoll`, ns timeout) for `robot/rt_wake`, which perception notifies
//! after each pose fix and safety verdict, and takes those inputs at once; when perception says
//! a scan started it polls for that scan's fix and verdict until they came (the scan poll,
//! `relay_poll.rs`); and it ticks once per period [`LEAD_NS`] before the cycle's next deadline
//! (the cycle publishes it), taking everything else (commands, plans, encoders) and sending the
//! cycle's outputs. After a stall the tick skips to the next slot on that grid instead of
//! running a catch-up burst. `relay_trace.rs` records which pass took each input.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use shared_types::channels::{Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::Stamp;

use crate::relay_poll::{thread_cpu_ns, ScanPolls};
use crate::relay_ports::{open_ports, RelaySide};
use crate::relay_trace::{tracer, TraceRecord, Via};
use crate::spsc::{ring, Consumer, Producer};

/// A channel could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The node or the relay thread.
    #[error("iceoryx2 node: {0}")]
    Node(String),
    /// A service.
    #[error(transparent)]
    Channel(#[from] shared_types::channel::ChannelError),
    /// The relay's SCHED_FIFO priority or core pin failed under `--require-rt`.
    #[error("relay thread: {0}")]
    Realtime(#[from] crate::rt_setup::RtError),
    /// The backup relay's SCHED_FIFO priority or core pin failed under `--require-rt`.
    #[error("backup relay thread: {0}")]
    BackupRealtime(crate::rt_setup::RtError),
    /// A port on a service.
    #[error("channel `{name}`: cannot create the {port}: {reason}")]
    Port {
        /// Service name without prefix.
        name: &'static str,
        /// Publisher or subscriber.
        port: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// The cycle's ends of the rings.
pub struct CycleSide {
    /// Operator commands, in order.
    pub command: Consumer<Command>,
    /// Plans (at most a few in flight; the relay keeps the newest when full).
    pub path: Consumer<TimedPath>,
    /// Pose fixes, in order.
    pub pose_fix: Consumer<PoseFix>,
    /// Safety verdicts / heartbeats, in order.
    pub safety: Consumer<Safety>,
    /// Encoder counts.
    pub encoder: Consumer<EncoderCounts>,
    /// Every cycle.
    pub odometry: Producer<Odometry>,
    /// 100 Hz.
    pub status: Producer<Status>,
    /// Every 100 cycles.
    pub timing: Producer<TimingBatch>,
    /// `sim/motor` duties, when the sim backend was asked for.
    pub motor: Option<Producer<MotorDuties>>,
    /// The cycle's next deadline, for the relay's phase.
    pub next_deadline: NextDeadline,
    /// Where the relay was when it took each input (for benchmarks; the cycle never reads it).
    pub trace: Option<Consumer<TraceRecord>>,
}

/// The cycle's next deadline (ns, `CLOCK_MONOTONIC`; 0 before the first), shared with the relay
/// so it ticks just before the cycle reads. One relaxed atomic store per cycle.
#[derive(Debug, Clone, Default)]
pub struct NextDeadline(Arc<AtomicU64>);

impl NextDeadline {
    /// Called by the cycle once it knows its next deadline. Real-time safe.
    pub fn set(&self, deadline: Stamp) {
        self.0.store(deadline.nanos, Ordering::Relaxed);
    }

    pub(crate) fn get(&self) -> Stamp {
        Stamp::from_nanos(self.0.load(Ordering::Relaxed))
    }
}

/// How long before the cycle's deadline the relay ticks (ns): enough for its wake latency
/// (p99 ~0.1 ms on this VM) and one pass over the subscribers, so what it takes reaches that
/// cycle's read.
pub const LEAD_NS: u64 = 200_000;
/// Event wakes allowed between two ticks before the relay falls back to sleeping to the tick.
const MAX_WAKES_PER_TICK: u32 = 16;
/// The relay's period when the cycle has not said its deadline yet (ns).
pub(crate) const PERIOD_NS: u64 = 1_000_000;

/// The relay's next tick after `now`: `lead_ns` ([`LEAD_NS`]) before a deadline on the cycle's grid
/// (`cycle_deadline` and whole periods from it), the first still ahead. After a stall, slots
/// that passed are skipped, never run in a burst; before the cycle's first deadline, one period.
pub fn next_tick(cycle_deadline: Stamp, now: Stamp, period_ns: u64, lead_ns: u64) -> Stamp {
    if cycle_deadline.nanos <= lead_ns {
        return now.add_nanos(period_ns);
    }
    let slot = Stamp::from_nanos(cycle_deadline.nanos - lead_ns);
    if slot > now {
        return slot;
    }
    slot.add_nanos((now.nanos_since(slot) / period_ns + 1) * period_ns)
}

/// How the relay thread runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct RelaySetup {
    /// SCHED_FIFO priority (best effort); `None`: normal.
    pub priority: Option<i32>,
    /// Pinned to this core (best effort): `[realtime] relay_core`, else the cycle's. Off the
    /// cycle's core a fix published just before a deadline is pushed while the cycle's core
    /// handles its timer; the scan poll then spins where perception is not pinned (issue #17).
    pub core: Option<usize>,
    /// `--require-rt`: a priority or pin that fails stops [`spawn`] with an error instead of a
    /// warning (a relay on the wrong core delays every input by up to a period).
    pub require: bool,
    /// The longest scan poll (ns), `[realtime] scan_poll_cap_us`.
    pub scan_poll_cap_ns: u64,
    /// The least time between two scan polls' starts (ns), `[realtime] scan_poll_gap_us`.
    pub scan_poll_gap_ns: u64,
    /// Leave pose fixes and safety verdicts to the backup relay (`RT_LOOP_BACKUP_ONLY=1`, only
    /// with a backup relay): no scan polls either. To test and measure the backup alone.
    pub backup_only: bool,
}

/// What the main relay is handed besides its setup when a backup relay runs.
#[derive(Default)]
pub struct Extra {
    /// The cycle's next deadline, shared with the backup relay (for its trace).
    pub next_deadline: NextDeadline,
    /// The backup relay's trace, drained into this relay's on each tick.
    pub backup_trace: Option<Consumer<TraceRecord>>,
}

/// The running relay; [`RelayThread::finish`] (or drop) sends what is queued and joins.
pub struct RelayThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

/// Opens all ports on a new thread (SCHED_FIFO at `priority` and pinned to `core` when given:
/// best effort, or required with `require`) and returns once they exist or failed. Configure time.
pub fn spawn(prefix: &str, with_motor: bool, setup: RelaySetup, extra: Extra) -> Result<(CycleSide, RelayThread), IoError> {
    let RelaySetup { priority, core, require, scan_poll_cap_ns, scan_poll_gap_ns, backup_only } = setup;
    let Extra { next_deadline, backup_trace } = extra;
    let (command_tx, command) = ring(64, Command::default());
    let (path_tx, path) = ring(2, TimedPath::EMPTY);
    let (pose_fix_tx, pose_fix) = ring(64, PoseFix::default());
    let (safety_tx, safety) = ring(64, Safety::default());
    let (encoder_tx, encoder) = ring(64, EncoderCounts::default());
    let (odometry, odometry_rx) = ring(1024, Odometry::default());
    let (status, status_rx) = ring(64, Status::default());
    let (timing, timing_rx) = ring(16, TimingBatch::EMPTY);
    let (motor, motor_rx) = ring(1024, MotorDuties::default());
    let (trace, trace_rx) = tracer();
    let mut relay = RelaySide {
        command: command_tx,
        path: path_tx,
        pose_fix: pose_fix_tx,
        safety: safety_tx,
        encoder: encoder_tx,
        odometry: odometry_rx,
        status: status_rx,
        timing: timing_rx,
        motor: motor_rx,
        pending_path: None,
        trace,
        deadline: next_deadline.clone(),
        safety_seq: 0,
        takes_fixes: !backup_only,
        backup_trace,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let deadline = next_deadline.clone();
    let lead_ns = LEAD_NS;
    let (ready_tx, ready_rx) = mpsc::channel();
    let (prefix, thread_stop) = (prefix.to_string(), stop.clone());
    let handle = std::thread::Builder::new()
        .name("rt-loop-relay".into())
        .spawn(move || {
            if let Err(e) = thread_realtime(priority, core, require, "relay thread", "`[realtime] relay_core` or `core`") {
                let _ = ready_tx.send(Err(e.into()));
                return;
            }
            let ports = match open_ports(&prefix, with_motor) {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            // Connect to the publishers that exist before the cycle starts.
            ports.receive(&mut relay);
            let _ = ready_tx.send(Ok(()));
            let mut tick = next_tick(deadline.get(), Stamp::now(), PERIOD_NS, lead_ns);
            // Wakes since the last tick: more than a handful per period means the listener stays
            // readable (a broken peer); then sleep to the tick rather than spin under SCHED_FIFO.
            let mut wakes = 0u32;
            let mut polls = ScanPolls::new(scan_poll_cap_ns, scan_poll_gap_ns);
            while !thread_stop.load(Ordering::Acquire) {
                let now = Stamp::now();
                if now >= tick {
                    relay.trace.pass = (Via::Tick, now);
                    ports.receive(&mut relay);
                    ports.send(&mut relay);
                    tick = next_tick(deadline.get(), Stamp::now(), PERIOD_NS, lead_ns);
                    wakes = 0;
                    continue;
                }
                wakes += 1;
                if wakes <= MAX_WAKES_PER_TICK && ports.wait_for_wake(tick.nanos_since(now)) {
                    // Woken by perception: drain the notifications (level-triggered, or the next
                    // wait returns at once), then take what they announced; a scan that started
                    // is polled for.
                    let scan = ports.take_wakes();
                    relay.trace.pass = (Via::Wake, Stamp::now());
                    ports.receive(&mut relay);
                    if let Some(cpu) = scan.filter(|_| relay.takes_fixes) {
                        tick = ports.poll_scan(&mut relay, &mut polls, cpu, tick, lead_ns);
                    }
                } else if Stamp::now() < tick {
                    // The listener keeps waking (or cannot be waited on): the grid alone.
                    let ts = tick.to_timespec();
                    // SAFETY: valid timespec, absolute sleep; EINTR only means an early wake.
                    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
                }
            }
            ports.send(&mut relay);
            relay.trace.write_dump();
            let ScanPolls { events, polls: n, capped, skipped: [same_core, unknown, too_soon], spin_ns, .. } = polls;
            tracing::info!(
                relay_on_cpu = crate::relay_poll::own_cpu(),
                scan_events = events,
                scan_polls = n,
                capped,
                skipped_same_core = same_core,
                skipped_cpu_unknown = unknown,
                skipped_too_soon = too_soon,
                spin_ms = spin_ns as f64 / 1e6,
                relay_cpu_ms = thread_cpu_ns() as f64 / 1e6,
                "relay stopped"
            );
        })
        .map_err(|e| IoError::Node(format!("cannot start the relay thread: {e}")))?;
    let cycle = CycleSide { command, path, pose_fix, safety, encoder, odometry, status, timing, motor: with_motor.then_some(motor), next_deadline, trace: Some(trace_rx) };
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((cycle, RelayThread { stop, handle: Some(handle) })),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(IoError::Node("the relay thread died while opening its ports".into())),
    }
}

/// A relay thread's SCHED_FIFO `priority` and `core` pin (calling thread; `name` and `core_key`
/// for the warnings): a failure is a warning (unpinned or at normal priority it still works,
/// only less well), or with `require` (`--require-rt`) the error. Also the backup relay's.
pub(crate) fn thread_realtime(priority: Option<i32>, core: Option<usize>, require: bool, name: &str, core_key: &str) -> Result<(), crate::rt_setup::RtError> {
    if let Some(p) = priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: valid param, calling thread. Failure leaves it at normal priority.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            let e = crate::rt_setup::RtError { step: "SCHED_FIFO", reason: format!("priority {p}: {}", std::io::Error::last_os_error()) };
            if require {
                return Err(e);
            }
            tracing::warn!("{name}: {e}; it runs at normal priority");
        }
    }
    if let Some(core) = core {
        if let Err(e) = crate::rt_setup::pin(core) {
            if require {
                return Err(e);
            }
            tracing::warn!("{name} ({core_key} {core}): {e}; it runs unpinned");
        }
    }
    Ok(())
}

impl RelayThread {
    /// Sends what is queued and stops the thread (not real-time: joins).
    pub fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

impl Drop for RelayThread {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_lead_the_cycle_and_skip_after_a_stall() {
        let ms = 1_000_000;
        let d = Stamp::from_nanos(1_000 * ms);
        let slot = Stamp::from_nanos(d.nanos - LEAD_NS);
        // Ahead of the slot before the cycle's deadline: that slot.
        assert_eq!(next_tick(d, Stamp::from_nanos(slot.nanos - 1), ms, LEAD_NS), slot);
        assert_eq!(next_tick(d, Stamp::from_nanos(slot.nanos - 300_000), ms, LEAD_NS), slot);
        // At or past it (the cycle has not moved its deadline yet): the next slot on the grid.
        assert_eq!(next_tick(d, slot, ms, LEAD_NS), slot.add_nanos(ms));
        // 50 ms behind after a stall: the next slot ahead, not fifty in a burst.
        assert_eq!(next_tick(d, d.add_nanos(50 * ms + ms / 2), ms, LEAD_NS), slot.add_nanos(51 * ms));
        // Before the cycle's first deadline: one period from now.
        assert_eq!(next_tick(Stamp::ZERO, d, ms, LEAD_NS), d.add_nanos(ms));
    }
}
