//! The relay thread: the only place iceoryx2 runs. It moves received inputs into SPSC rings for
//! the cycle and sends what the cycle queued. iceoryx2 0.10 allocates an `Rc` per loaned sample
//! and opens shared-memory files when a peer (re)connects, so neither may happen on the
//! real-time thread (README, "Real-time structure").
//!
//! When it runs (issue #17: an input must be used by the first cycle that starts after it was
//! published): it waits on a WaitSet for `robot/rt_wake`, which perception notifies after each
//! pose fix and safety verdict, and takes those inputs at once; and it ticks once per period
//! [`LEAD_NS`] before the cycle's next deadline (the cycle publishes it), taking everything else
//! (commands, plans, encoders) and sending the cycle's outputs. After a stall the tick skips to
//! the next slot on that grid instead of running a catch-up burst.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channels::{Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::{Channel, Stamp};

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

    fn get(&self) -> Stamp {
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
const PERIOD_NS: u64 = 1_000_000;

/// The relay's next tick after `now`: [`LEAD_NS`] before a deadline on the cycle's grid
/// (`cycle_deadline` and whole periods from it), the first still ahead. After a stall, slots
/// that passed are skipped, never run in a burst; before the cycle's first deadline, one period.
pub fn next_tick(cycle_deadline: Stamp, now: Stamp, period_ns: u64) -> Stamp {
    if cycle_deadline.nanos <= LEAD_NS {
        return now.add_nanos(period_ns);
    }
    let slot = Stamp::from_nanos(cycle_deadline.nanos - LEAD_NS);
    if slot > now {
        return slot;
    }
    slot.add_nanos((now.nanos_since(slot) / period_ns + 1) * period_ns)
}

struct RelaySide {
    command: Producer<Command>,
    path: Producer<TimedPath>,
    pose_fix: Producer<PoseFix>,
    safety: Producer<Safety>,
    encoder: Producer<EncoderCounts>,
    odometry: Consumer<Odometry>,
    status: Consumer<Status>,
    timing: Consumer<TimingBatch>,
    motor: Consumer<MotorDuties>,
    /// The newest plan that found the ring full; sent first next tick (a plan is never lost).
    pending_path: Option<Box<TimedPath>>,
}

struct Ports {
    command: Subscriber<ipc::Service, Command, ()>,
    path: Subscriber<ipc::Service, TimedPath, ()>,
    pose_fix: Subscriber<ipc::Service, PoseFix, ()>,
    safety: Subscriber<ipc::Service, Safety, ()>,
    encoder: Subscriber<ipc::Service, EncoderCounts, ()>,
    odometry: Publisher<ipc::Service, Odometry, ()>,
    status: Publisher<ipc::Service, Status, ()>,
    timing: Publisher<ipc::Service, TimingBatch, ()>,
    motor: Option<Publisher<ipc::Service, MotorDuties, ()>>,
    /// `robot/rt_wake`: perception published a pose fix or safety verdict.
    wake: Listener<ipc::Service>,
    _node: Node<ipc::Service>,
}

fn subscriber<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Result<Subscriber<ipc::Service, T, ()>, IoError> {
    shared_types::channel::open::<ipc::Service, T>(node, prefix)?
        .subscriber_builder()
        .create()
        .map_err(|e| IoError::Port { name: T::SPEC.name, port: "subscriber", reason: format!("{e:?}") })
}

fn publisher<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Result<Publisher<ipc::Service, T, ()>, IoError> {
    shared_types::channel::open::<ipc::Service, T>(node, prefix)?
        .publisher_builder()
        .create()
        .map_err(|e| IoError::Port { name: T::SPEC.name, port: "publisher", reason: format!("{e:?}") })
}

fn open_ports(prefix: &str, with_motor: bool) -> Result<Ports, IoError> {
    // rt-loop handles SIGINT/SIGTERM itself, to reach neutral first.
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IoError::Node(format!("{e:?}")))?;
    Ok(Ports {
        command: subscriber(&node, prefix)?,
        path: subscriber(&node, prefix)?,
        pose_fix: subscriber(&node, prefix)?,
        safety: subscriber(&node, prefix)?,
        encoder: subscriber(&node, prefix)?,
        odometry: publisher(&node, prefix)?,
        status: publisher(&node, prefix)?,
        timing: publisher(&node, prefix)?,
        motor: if with_motor { Some(publisher(&node, prefix)?) } else { None },
        wake: shared_types::channels::rt_wake::open(&node, prefix)?
            .listener_builder()
            .create()
            .map_err(|e| IoError::Port { name: shared_types::channels::rt_wake::NAME, port: "listener", reason: format!("{e:?}") })?,
        _node: node,
    })
}

/// Moves every received sample into its ring (dropped and counted by the ring when full).
fn forward<T: Channel + Copy + Send>(sub: &Subscriber<ipc::Service, T, ()>, ring: &mut Producer<T>) {
    while let Ok(Some(sample)) = sub.receive() {
        ring.push(*sample);
    }
}

impl Ports {
    /// Takes everything received. Cheap when nothing came (one atomic check per subscriber).
    fn receive(&self, r: &mut RelaySide) {
        if let Some(path) = r.pending_path.take_if(|_| !r.path.is_full()) {
            r.path.push(*path);
        }
        while let Ok(Some(sample)) = self.path.receive() {
            if r.path.is_full() {
                let pending = r.pending_path.get_or_insert_with(|| Box::new(TimedPath::EMPTY));
                **pending = *sample;
            } else {
                r.path.push(*sample);
            }
        }
        forward(&self.pose_fix, &mut r.pose_fix);
        forward(&self.safety, &mut r.safety);
        forward(&self.encoder, &mut r.encoder);
        forward(&self.command, &mut r.command);
    }

    /// A refused send (a slow subscriber) is that subscriber's loss, never the cycle's.
    fn send(&self, r: &mut RelaySide) {
        while let Some(d) = r.motor.pop() {
            if let Some(m) = &self.motor {
                let _ = m.send_copy(d);
            }
        }
        while let Some(o) = r.odometry.pop() {
            let _ = self.odometry.send_copy(o);
        }
        while let Some(s) = r.status.pop() {
            let _ = self.status.send_copy(s);
        }
        while r.timing.pop_with(|t| {
            if let Ok(sample) = self.timing.loan_uninit() {
                let _ = sample.write_payload(*t).send();
            }
        })
        .is_some()
        {}
    }
}

/// The running relay; [`RelayThread::finish`] (or drop) sends what is queued and joins.
pub struct RelayThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

/// Opens all ports on a new thread (SCHED_FIFO at `priority` when given, best effort) and
/// returns once they exist or failed. Configure time.
pub fn spawn(prefix: &str, with_motor: bool, priority: Option<i32>) -> Result<(CycleSide, RelayThread), IoError> {
    let (command_tx, command) = ring(64, Command::default());
    let (path_tx, path) = ring(2, TimedPath::EMPTY);
    let (pose_fix_tx, pose_fix) = ring(64, PoseFix::default());
    let (safety_tx, safety) = ring(64, Safety::default());
    let (encoder_tx, encoder) = ring(64, EncoderCounts::default());
    let (odometry, odometry_rx) = ring(1024, Odometry::default());
    let (status, status_rx) = ring(64, Status::default());
    let (timing, timing_rx) = ring(16, TimingBatch::EMPTY);
    let (motor, motor_rx) = ring(1024, MotorDuties::default());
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
    };
    let stop = Arc::new(AtomicBool::new(false));
    let next_deadline = NextDeadline::default();
    let deadline = next_deadline.clone();
    let (ready_tx, ready_rx) = mpsc::channel();
    let (prefix, thread_stop) = (prefix.to_string(), stop.clone());
    let handle = std::thread::Builder::new()
        .name("rt-loop-relay".into())
        .spawn(move || {
            if let Some(p) = priority {
                let param = libc::sched_param { sched_priority: p };
                // SAFETY: valid param, calling thread. Failure leaves it at normal priority.
                unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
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
            let waitset = WaitSetBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>();
            let guard = waitset.as_ref().ok().and_then(|w| w.attach_notification(&ports.wake).ok());
            let _ = ready_tx.send(Ok(()));
            let mut tick = next_tick(deadline.get(), Stamp::now(), PERIOD_NS);
            // Wakes since the last tick: more than a handful per period means the listener stays
            // readable (a broken peer); then sleep to the tick rather than spin under SCHED_FIFO.
            let mut wakes = 0u32;
            while !thread_stop.load(Ordering::Acquire) {
                let now = Stamp::now();
                if now >= tick {
                    ports.receive(&mut relay);
                    ports.send(&mut relay);
                    tick = next_tick(deadline.get(), Stamp::now(), PERIOD_NS);
                    wakes = 0;
                    continue;
                }
                wakes += 1;
                let woken = match (&waitset, &guard) {
                    (Ok(waitset), Some(guard)) if wakes <= MAX_WAKES_PER_TICK => waitset
                        .wait_and_process_once_with_timeout(
                            |id| {
                                if id.has_event_from(guard) {
                                    // Level-triggered: drain, or the next wait returns at once.
                                    let _ = ports.wake.try_wait(|_| {});
                                }
                                CallbackProgression::Continue
                            },
                            Duration::from_nanos(tick.nanos_since(now)),
                        )
                        .is_ok(),
                    _ => false,
                };
                if woken {
                    // Woken by perception (or the timeout, then the tick follows at once).
                    ports.receive(&mut relay);
                } else {
                    // No WaitSet (or it keeps waking): the grid alone, sleeping to the tick.
                    let ts = tick.to_timespec();
                    // SAFETY: valid timespec, absolute sleep; EINTR only means an early wake.
                    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
                }
            }
            ports.send(&mut relay);
        })
        .map_err(|e| IoError::Node(format!("cannot start the relay thread: {e}")))?;
    let cycle = CycleSide { command, path, pose_fix, safety, encoder, odometry, status, timing, motor: with_motor.then_some(motor), next_deadline };
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((cycle, RelayThread { stop, handle: Some(handle) })),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(IoError::Node("the relay thread died while opening its ports".into())),
    }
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
        assert_eq!(next_tick(d, Stamp::from_nanos(slot.nanos - 1), ms), slot);
        assert_eq!(next_tick(d, Stamp::from_nanos(slot.nanos - 300_000), ms), slot);
        // At or past it (the cycle has not moved its deadline yet): the next slot on the grid.
        assert_eq!(next_tick(d, slot, ms), slot.add_nanos(ms));
        // 50 ms behind after a stall: the next slot ahead, not fifty in a burst.
        assert_eq!(next_tick(d, d.add_nanos(50 * ms + ms / 2), ms), slot.add_nanos(51 * ms));
        // Before the cycle's first deadline: one period from now.
        assert_eq!(next_tick(Stamp::ZERO, d, ms), d.add_nanos(ms));
    }
}
