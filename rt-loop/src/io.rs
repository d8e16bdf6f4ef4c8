//! The iceoryx2 edge of the cycle: subscribers polled once per cycle (non-blocking), publishers
//! written with `send_copy`. Opening allocates (configure); [`Io::read`] and the `publish_*`
//! methods are real-time safe (samples are loaned from shared memory; no `notify()`).

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channels::{Command, EncoderCounts, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::{Channel, Stamp};

use crate::controller::Controller;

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

/// The node and every port of rt-loop.
pub struct Io {
    /// The node (kept for the motor backend, which opens its own channel on it).
    pub node: Node<ipc::Service>,
    command: Subscriber<ipc::Service, Command, ()>,
    path: Subscriber<ipc::Service, TimedPath, ()>,
    pose_fix: Subscriber<ipc::Service, PoseFix, ()>,
    safety: Subscriber<ipc::Service, Safety, ()>,
    encoder: Subscriber<ipc::Service, EncoderCounts, ()>,
    odometry: Publisher<ipc::Service, Odometry, ()>,
    status: Publisher<ipc::Service, Status, ()>,
    timing: Publisher<ipc::Service, TimingBatch, ()>,
    seen: Seen,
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

impl Io {
    /// Creates the node (with iceoryx2's signal handling disabled: rt-loop handles SIGINT and
    /// SIGTERM itself, to reach neutral first) and opens every channel under `prefix`.
    pub fn open(prefix: &str) -> Result<Io, IoError> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IoError::Node(format!("{e:?}")))?;
        Ok(Io {
            command: subscriber(&node, prefix)?,
            path: subscriber(&node, prefix)?,
            pose_fix: subscriber(&node, prefix)?,
            safety: subscriber(&node, prefix)?,
            encoder: subscriber(&node, prefix)?,
            odometry: publisher(&node, prefix)?,
            status: publisher(&node, prefix)?,
            timing: publisher(&node, prefix)?,
            node,
            seen: Seen::default(),
        })
    }

    /// Drains every subscriber once into `controller` (commands and fixes in order; only the
    /// newest path, which is copied into the controller's preallocated buffer).
    pub fn read(&mut self, now: Stamp, controller: &mut Controller) -> Seen {
        let mut errors = 0u64;
        self.seen.applied_fix_seq = 0;
        loop {
            match self.command.receive() {
                Ok(Some(sample)) => controller.command(now, &sample),
                Ok(None) => break,
                Err(_) => { errors += 1; break }
            }
        }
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
        self.seen.receive_errors += errors;
        self.seen
    }

    /// Publishes the model pose (every cycle).
    pub fn publish_odometry(&self, odometry: Odometry) {
        // A full or vanished subscriber is its problem, not the cycle's: nothing to do but go on.
        let _ = self.odometry.send_copy(odometry);
    }

    /// Publishes the status (100 Hz).
    pub fn publish_status(&self, status: Status) {
        let _ = self.status.send_copy(status);
    }

    /// Publishes a batch of cycle records (every 100 cycles).
    pub fn publish_timing(&self, batch: &TimingBatch) {
        if let Ok(sample) = self.timing.loan_uninit() {
            let _ = sample.write_payload(*batch).send();
        }
    }
}
