//! The iceoryx2 edge of the cycle: subscribers polled once per cycle (non-blocking); outputs
//! pushed into SPSC rings that the publishing thread sends (iceoryx2 0.10 allocates on every
//! loan, see `publisher.rs`). Opening allocates (configure); [`Io::read`] and the `publish_*`
//! methods are real-time safe. No `notify()` anywhere.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use shared_types::channels::{Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::{Channel, Stamp};

use crate::controller::Controller;
use crate::publisher::{self, Outbox, PublisherThread};
use crate::spsc::Producer;

/// A channel could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The node.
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

/// What the cycle read, for its timing record.
#[derive(Debug, Clone, Copy, Default)]
pub struct Seen {
    /// Scan and publish stamps of the newest pose fix received so far.
    pub pose_fix: (Stamp, Stamp),
    /// Scan stamp of the newest safety message.
    pub safety_scan: Stamp,
    /// Seq of a pose fix received this cycle (0: none).
    pub applied_fix_seq: u64,
    /// Receive errors so far.
    pub receive_errors: u64,
}

/// The node with rt-loop's subscribers, and the outbox of the publishing thread.
pub struct Io {
    _node: Node<ipc::Service>,
    command: Subscriber<ipc::Service, Command, ()>,
    path: Subscriber<ipc::Service, TimedPath, ()>,
    pose_fix: Subscriber<ipc::Service, PoseFix, ()>,
    safety: Subscriber<ipc::Service, Safety, ()>,
    encoder: Subscriber<ipc::Service, EncoderCounts, ()>,
    outbox: Outbox,
    motor: Option<Producer<MotorDuties>>,
    thread: PublisherThread,
    seen: Seen,
}

fn subscriber<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Result<Subscriber<ipc::Service, T, ()>, IoError> {
    shared_types::channel::open::<ipc::Service, T>(node, prefix)?
        .subscriber_builder()
        .create()
        .map_err(|e| IoError::Port { name: T::SPEC.name, port: "subscriber", reason: format!("{e:?}") })
}

impl Io {
    /// Creates the node (with iceoryx2's signal handling disabled: rt-loop handles SIGINT and
    /// SIGTERM itself, to reach neutral first), opens every channel under `prefix` and starts the
    /// publishing thread (with `sim/motor` when `with_motor`).
    pub fn open(prefix: &str, with_motor: bool) -> Result<Io, IoError> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IoError::Node(format!("{e:?}")))?;
        let spawned = publisher::spawn(prefix, with_motor)?;
        Ok(Io {
            command: subscriber(&node, prefix)?,
            path: subscriber(&node, prefix)?,
            pose_fix: subscriber(&node, prefix)?,
            safety: subscriber(&node, prefix)?,
            encoder: subscriber(&node, prefix)?,
            _node: node,
            outbox: spawned.outbox,
            motor: spawned.motor,
            thread: spawned.thread,
            seen: Seen::default(),
        })
    }

    /// The `sim/motor` producer, for the sim backend (once).
    pub fn take_motor(&mut self) -> Option<Producer<MotorDuties>> {
        self.motor.take()
    }

    /// Connects to every publisher that exists now, so the cycle does not do it (connecting
    /// allocates; it happens again only when a peer process appears or restarts).
    pub fn connect(&self) {
        let _ = self.command.update_connections();
        let _ = self.path.update_connections();
        let _ = self.pose_fix.update_connections();
        let _ = self.safety.update_connections();
        let _ = self.encoder.update_connections();
    }

    /// Sends what is queued and stops the publishing thread (end of run; not real-time).
    pub fn finish(&mut self) {
        self.thread.finish();
    }

    /// Drains every subscriber once into `controller`: the newest path (copied into the
    /// controller's preallocated buffer), pose fixes and safety in order, encoders, then commands
    /// in order.
    pub fn read(&mut self, now: Stamp, controller: &mut Controller) -> Seen {
        let mut errors = 0u64;
        self.seen.applied_fix_seq = 0;
        let mut newest_path = None;
        loop {
            match self.path.receive() {
                Ok(Some(sample)) => newest_path = Some(sample),
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
        if let Some(sample) = newest_path {
            controller.path(now, &sample);
        }
        loop {
            match self.pose_fix.receive() {
                Ok(Some(sample)) => {
                    controller.pose_fix(now, &sample);
                    self.seen.pose_fix = self.seen.pose_fix.max((sample.scan_stamp, sample.publish_stamp));
                    self.seen.applied_fix_seq = sample.seq;
                }
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
        loop {
            match self.safety.receive() {
                Ok(Some(sample)) => {
                    controller.safety(now, &sample);
                    self.seen.safety_scan = self.seen.safety_scan.max(sample.scan_stamp);
                }
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
        loop {
            match self.encoder.receive() {
                Ok(Some(sample)) => controller.encoder(now, &sample),
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
        // Commands last: a start that arrives with the first plan finds it loaded.
        loop {
            match self.command.receive() {
                Ok(Some(sample)) => controller.command(now, &sample),
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
        self.seen.receive_errors += errors;
        self.seen
    }

    /// Queues the model pose (every cycle).
    pub fn publish_odometry(&mut self, odometry: Odometry) {
        // A full ring means the publishing thread fell behind: drop (counted), never wait.
        self.outbox.odometry.push(odometry);
    }

    /// Queues the status (100 Hz).
    pub fn publish_status(&mut self, status: Status) {
        self.outbox.status.push(status);
    }

    /// Queues a batch of cycle records (every 100 cycles).
    pub fn publish_timing(&mut self, batch: &TimingBatch) {
        self.outbox.timing.push(*batch);
    }

    /// Outputs dropped because the publishing thread fell behind.
    pub fn dropped_outputs(&self) -> u64 {
        self.outbox.odometry.dropped() + self.outbox.status.dropped() + self.outbox.timing.dropped()
    }
}
