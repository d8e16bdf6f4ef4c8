//! The relay thread: the only place iceoryx2 runs. Every 1 ms (absolute grid) it receives the
//! inputs into SPSC rings for the cycle and sends what the cycle queued. iceoryx2 0.10 allocates
//! an `Rc` per loaned sample and opens shared-memory files when a peer (re)connects, so neither
//! may happen on the real-time thread (README, "Real-time structure"). Costs ≤ ~1 ms of latency
//! each way, against 100 ms scans and a 300 ms heartbeat limit.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channels::{Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::{Channel, Stamp};

use crate::io::IoError;
use crate::spsc::{ring, Consumer, Producer};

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
            let _ = ready_tx.send(Ok(()));
            let mut tick = Stamp::now();
            while !thread_stop.load(Ordering::Acquire) {
                tick = tick.add_nanos(1_000_000);
                let ts = tick.to_timespec();
                // SAFETY: valid timespec, absolute sleep; EINTR only means an early tick.
                unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
                ports.receive(&mut relay);
                ports.send(&mut relay);
            }
            ports.send(&mut relay);
        })
        .map_err(|e| IoError::Node(format!("cannot start the relay thread: {e}")))?;
    let cycle = CycleSide { command, path, pose_fix, safety, encoder, odometry, status, timing, motor: with_motor.then_some(motor) };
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
