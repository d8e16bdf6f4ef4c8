//! The backup relay (issue #17, `[realtime] backup_relay_core`, off when absent): a second
//! relay thread for pose fixes and safety verdicts only, with its own iceoryx2 node,
//! subscribers and `robot/rt_wake` listener, pushing into rings of its own that the cycle merges
//! with the main relay's (`relay_merge.rs`: each input used once, from whichever pushed first).
//!
//! Why: with the main relay on core 0 (`relay_core`) and perception pinned to the cycle's core
//! 1, every late fix of session 9's quiet traces was taken by the main relay's scan poll
//! 105–270 µs after its publish, while it was spinning: core 0's vCPU was not running (the
//! hypervisor's steal, which the guest cannot prevent). This thread sits on the cycle's core, at
//! SCHED_FIFO `priority` − 20: below the cycle (which never waits for it), above perception
//! (SCHED_OTHER, pinned there). When perception notifies after a fix or verdict, the kernel wakes
//! this thread on the core perception runs on and it preempts perception at once, so it does
//! not need another vCPU to be scheduled.
//!
//! It only waits in `ppoll` on the wake event and never spins: a spin on the cycle's core would
//! starve perception. A notifier that never stops gets at most [`MAX_PASSES`] passes per
//! [`WINDOW_NS`], then the thread sleeps to the window's end. Commands stay with the main relay:
//! `robot` runs on any core, so a same-core wake gains nothing there, and commands come from
//! several publishers at once with seqs of their own, which the stamp order of the merge could
//! drop (a dropped command is worse than a late one).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channels::{rt_wake, PoseFix, Safety};
use shared_types::Stamp;

use crate::relay::{thread_realtime, IoError, NextDeadline};
use crate::relay_poll::wait_readable;
use crate::relay_ports::{forward_traced, subscriber};
use crate::relay_trace::{TracedInput, Tracer, Via};
use crate::spsc::{ring, Consumer, Producer};

/// The longest wait before the stop flag is looked at again (ns): 100 wakes a second, a few µs
/// each.
const WAIT_NS: u64 = 10_000_000;
/// The window of the pass budget (ns).
const WINDOW_NS: u64 = 10_000_000;
/// Passes allowed per window: perception's ~3 events per scan (10 Hz) and its heartbeats fit many
/// times over; a runaway notifier gets at most this many passes of a few µs per window.
const MAX_PASSES: u32 = 8;

/// How the backup relay runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct BackupSetup {
    /// SCHED_FIFO priority (best effort); `None`: normal.
    pub priority: Option<i32>,
    /// Pinned to this core (best effort): `[realtime] backup_relay_core`.
    pub core: Option<usize>,
    /// `--require-rt`: a priority or pin that fails is an error.
    pub require: bool,
}

/// The cycle's ends of the backup's rings.
pub struct BackupRings {
    /// Pose fixes, in order.
    pub pose_fix: Consumer<PoseFix>,
    /// Safety verdicts / heartbeats, in order.
    pub safety: Consumer<Safety>,
}

/// The running backup relay; [`BackupThread::finish`] (or drop) stops and joins it.
pub struct BackupThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

struct Ports {
    pose_fix: Subscriber<ipc::Service, PoseFix, ()>,
    safety: Subscriber<ipc::Service, Safety, ()>,
    wake: Listener<ipc::Service>,
    _node: Node<ipc::Service>,
}

fn open_ports(prefix: &str) -> Result<Ports, IoError> {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IoError::Node(format!("{e:?}")))?;
    Ok(Ports {
        pose_fix: subscriber(&node, prefix)?,
        safety: subscriber(&node, prefix)?,
        wake: rt_wake::open(&node, prefix)?
            .listener_builder()
            .create()
            .map_err(|e| IoError::Port { name: rt_wake::NAME, port: "listener (backup relay)", reason: format!("{e:?}") })?,
        _node: node,
    })
}

/// What the backup did, logged when it stops.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    passes: u64,
    fixes: u64,
    verdicts: u64,
    /// Windows in which the pass budget ran out.
    throttled: u64,
}

fn pass(ports: &Ports, fix: &mut Producer<PoseFix>, safety: &mut Producer<Safety>, trace: &mut Tracer, deadline: &NextDeadline, counts: &mut Counts) {
    // Drain the notifications first (level-triggered: else the next wait returns at once).
    let _ = ports.wake.try_wait(|_| {});
    trace.pass = (Via::Backup, Stamp::now());
    counts.passes += 1;
    counts.fixes += forward_traced(&ports.pose_fix, fix, trace, TracedInput::PoseFix, deadline, |f: &PoseFix| (f.seq, f.publish_stamp));
    counts.verdicts += forward_traced(&ports.safety, safety, trace, TracedInput::Safety, deadline, |s: &Safety| (s.seq, s.publish_stamp));
}

/// `RT_LOOP_BACKUP_ONLY=1`: the main relay leaves pose fixes and safety verdicts to the backup
/// relay (no scan polls either), to test and measure the backup alone. Without a backup relay
/// it is ignored with a warning: nothing would take them.
pub fn backup_only(has_backup: bool) -> bool {
    let asked = std::env::var_os("RT_LOOP_BACKUP_ONLY").is_some_and(|v| v == "1");
    if asked && !has_backup {
        tracing::warn!("RT_LOOP_BACKUP_ONLY=1 without `[realtime] backup_relay_core`: ignored, the main relay takes pose fixes and verdicts");
    }
    asked && has_backup
}

/// Opens the backup's ports on a new thread (SCHED_FIFO at `priority` and pinned to `core` when
/// given) and returns once they exist or failed, with the rings. Configure time. `deadline` is
/// the cycle's next deadline and `trace` a [`crate::relay_trace::ring_tracer`] whose reader the
/// main relay drains into its own trace ([`crate::relay_trace::Tracer::absorb`]).
pub fn spawn(prefix: &str, setup: BackupSetup, deadline: NextDeadline, mut trace: Tracer) -> Result<(BackupRings, BackupThread), IoError> {
    let BackupSetup { priority, core, require } = setup;
    let (mut fix_tx, pose_fix) = ring(64, PoseFix::default());
    let (mut safety_tx, safety) = ring(64, Safety::default());
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let (prefix, thread_stop) = (prefix.to_string(), stop.clone());
    let handle = std::thread::Builder::new()
        .name("rt-loop-backup".into())
        .spawn(move || {
            if let Err(e) = thread_realtime(priority, core, require, "backup relay thread", "`[realtime] backup_relay_core`") {
                let _ = ready_tx.send(Err(IoError::BackupRealtime(e)));
                return;
            }
            let ports = match open_ports(&prefix) {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let mut counts = Counts::default();
            // Connect to the publishers that exist before the cycle starts.
            pass(&ports, &mut fix_tx, &mut safety_tx, &mut trace, &deadline, &mut counts);
            let _ = ready_tx.send(Ok(()));
            let (mut window, mut in_window) = (Stamp::now(), 0u32);
            while !thread_stop.load(Ordering::Acquire) {
                if !wait_readable(&ports.wake, WAIT_NS) {
                    continue;
                }
                let now = Stamp::now();
                if now.nanos_since(window) >= WINDOW_NS {
                    (window, in_window) = (now, 0);
                }
                in_window += 1;
                if in_window > MAX_PASSES {
                    // A notifier gone wild: no more passes this window (the main relay's tick
                    // still takes everything), so perception keeps its core.
                    counts.throttled += 1;
                    let ts = window.add_nanos(WINDOW_NS).to_timespec();
                    // SAFETY: valid timespec, absolute sleep; EINTR only means an early wake.
                    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
                    continue;
                }
                pass(&ports, &mut fix_tx, &mut safety_tx, &mut trace, &deadline, &mut counts);
            }
            let Counts { passes, fixes, verdicts, throttled } = counts;
            tracing::info!(
                on_cpu = crate::relay_poll::own_cpu(),
                passes,
                fixes,
                verdicts,
                throttled_windows = throttled,
                dropped_full = fix_tx.dropped() + safety_tx.dropped(),
                cpu_ms = crate::relay_poll::thread_cpu_ns() as f64 / 1e6,
                "backup relay stopped"
            );
        })
        .map_err(|e| IoError::Node(format!("cannot start the backup relay thread: {e}")))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((BackupRings { pose_fix, safety }, BackupThread { stop, handle: Some(handle) })),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(IoError::Node("the backup relay thread died while opening its ports".into())),
    }
}

impl BackupThread {
    /// Stops the thread (not real-time: joins; at most one wait, [`WAIT_NS`]).
    pub fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

impl Drop for BackupThread {
    fn drop(&mut self) {
        self.finish();
    }
}
