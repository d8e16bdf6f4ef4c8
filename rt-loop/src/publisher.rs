//! The publishing thread: takes the cycle's outputs from SPSC rings and sends them on iceoryx2
//! (`robot/odometry`, `robot/status`, `robot/timing`, `sim/motor`). It runs at normal priority
//! on its own 1 kHz absolute grid, so a sample leaves at most ~1 ms after its cycle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use shared_types::channels::{MotorDuties, Odometry, Status, TimingBatch};
use shared_types::{Channel, Stamp};

use crate::io::IoError;
use crate::spsc::{ring, Consumer, Producer};

/// The cycle's side: one producer per output channel.
pub struct Outbox {
    /// Every cycle.
    pub odometry: Producer<Odometry>,
    /// 100 Hz.
    pub status: Producer<Status>,
    /// Every 100 cycles.
    pub timing: Producer<TimingBatch>,
}

struct Inbox {
    odometry: Consumer<Odometry>,
    status: Consumer<Status>,
    timing: Consumer<TimingBatch>,
    motor: Consumer<MotorDuties>,
}

/// The running thread; [`PublisherThread::finish`] (or drop) sends what is left and joins.
pub struct PublisherThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

fn publisher<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Result<Publisher<ipc::Service, T, ()>, IoError> {
    shared_types::channel::open::<ipc::Service, T>(node, prefix)?
        .publisher_builder()
        .create()
        .map_err(|e| IoError::Port { name: T::SPEC.name, port: "publisher", reason: format!("{e:?}") })
}

struct Ports {
    odometry: Publisher<ipc::Service, Odometry, ()>,
    status: Publisher<ipc::Service, Status, ()>,
    timing: Publisher<ipc::Service, TimingBatch, ()>,
    motor: Option<Publisher<ipc::Service, MotorDuties, ()>>,
    _node: Node<ipc::Service>,
}

fn open_ports(prefix: &str, with_motor: bool) -> Result<Ports, IoError> {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IoError::Node(format!("{e:?}")))?;
    Ok(Ports {
        odometry: publisher(&node, prefix)?,
        status: publisher(&node, prefix)?,
        timing: publisher(&node, prefix)?,
        motor: if with_motor { Some(publisher(&node, prefix)?) } else { None },
        _node: node,
    })
}

impl Ports {
    /// Sends everything queued. A refused send (no room at a slow subscriber) is that
    /// subscriber's loss; the rings keep the cycle independent of it.
    fn drain(&self, inbox: &mut Inbox) {
        while let Some(d) = inbox.motor.pop() {
            if let Some(m) = &self.motor {
                let _ = m.send_copy(d);
            }
        }
        while let Some(o) = inbox.odometry.pop() {
            let _ = self.odometry.send_copy(o);
        }
        while let Some(s) = inbox.status.pop() {
            let _ = self.status.send_copy(s);
        }
        while let Some(t) = inbox.timing.pop() {
            if let Ok(sample) = self.timing.loan_uninit() {
                let _ = sample.write_payload(t).send();
            }
        }
    }
}

/// The thread's handle and the producers the cycle writes into.
pub struct Spawned {
    /// Odometry, status, timing.
    pub outbox: Outbox,
    /// `sim/motor` duties (the sim backend's end), when asked for.
    pub motor: Option<Producer<MotorDuties>>,
    /// The thread.
    pub thread: PublisherThread,
}

/// Opens the publishers on a new thread and returns once they exist (or failed).
pub fn spawn(prefix: &str, with_motor: bool) -> Result<Spawned, IoError> {
    let (odometry, odometry_rx) = ring(1024);
    let (status, status_rx) = ring(64);
    let (timing, timing_rx) = ring(16);
    let (motor, motor_rx) = ring(1024);
    let mut inbox = Inbox { odometry: odometry_rx, status: status_rx, timing: timing_rx, motor: motor_rx };
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let prefix = prefix.to_string();
    let thread_stop = stop.clone();
    let handle = std::thread::Builder::new()
        .name("rt-loop-publish".into())
        .spawn(move || {
            let ports = match open_ports(&prefix, with_motor) {
                Ok(p) => {
                    let _ = ready_tx.send(Ok(()));
                    p
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let mut tick = Stamp::now();
            while !thread_stop.load(Ordering::Acquire) {
                tick = tick.add_nanos(1_000_000);
                let ts = tick.to_timespec();
                // SAFETY: valid timespec, absolute sleep; EINTR just means an early drain.
                unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
                ports.drain(&mut inbox);
            }
            ports.drain(&mut inbox);
        })
        .map_err(|e| IoError::Node(format!("cannot start the publishing thread: {e}")))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(Spawned {
            outbox: Outbox { odometry, status, timing },
            motor: with_motor.then_some(motor),
            thread: PublisherThread { stop, handle: Some(handle) },
        }),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(IoError::Node("the publishing thread died while opening its ports".into())),
    }
}

impl PublisherThread {
    /// Sends what is queued and stops the thread (not real-time: joins).
    pub fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(handle) = self.handle.take() {
            let _ = handle.join();
        }
    }
}

impl Drop for PublisherThread {
    fn drop(&mut self) {
        self.finish();
    }
}
