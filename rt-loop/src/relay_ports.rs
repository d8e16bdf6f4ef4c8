//! The relay's ports: the iceoryx2 subscribers and publishers it serves and what it does with
//! them in one pass (receive into the cycle's rings, send what the cycle queued). Split from
//! `relay.rs`, which owns the thread and its loop.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channels::{Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::{Channel, Stamp};

use crate::relay::{IoError, NextDeadline};
use crate::relay_trace::{TracedInput, Tracer};
use crate::spsc::{Consumer, Producer};

pub(crate) struct RelaySide {
    pub(crate) command: Producer<Command>,
    pub(crate) path: Producer<TimedPath>,
    pub(crate) pose_fix: Producer<PoseFix>,
    pub(crate) safety: Producer<Safety>,
    pub(crate) encoder: Producer<EncoderCounts>,
    pub(crate) odometry: Consumer<Odometry>,
    pub(crate) status: Consumer<Status>,
    pub(crate) timing: Consumer<TimingBatch>,
    pub(crate) motor: Consumer<MotorDuties>,
    /// The newest plan that found the ring full; sent first next tick (a plan is never lost).
    pub(crate) pending_path: Option<Box<TimedPath>>,
    /// Where the relay was when it took each input.
    pub(crate) trace: Tracer,
    /// The cycle's next deadline.
    pub(crate) deadline: NextDeadline,
    /// Safety verdicts forwarded so far (the scan poll ends on the next one).
    pub(crate) safety_seq: u64,
    /// False with `RT_LOOP_BACKUP_ONLY`: pose fixes and verdicts are the backup relay's alone.
    pub(crate) takes_fixes: bool,
    /// The backup relay's trace records, kept with this relay's (`relay_backup.rs`).
    pub(crate) backup_trace: Option<Consumer<crate::relay_trace::TraceRecord>>,
}

pub(crate) struct Ports {
    pub(crate) command: Subscriber<ipc::Service, Command, ()>,
    pub(crate) path: Subscriber<ipc::Service, TimedPath, ()>,
    pub(crate) pose_fix: Subscriber<ipc::Service, PoseFix, ()>,
    pub(crate) safety: Subscriber<ipc::Service, Safety, ()>,
    pub(crate) encoder: Subscriber<ipc::Service, EncoderCounts, ()>,
    pub(crate) odometry: Publisher<ipc::Service, Odometry, ()>,
    pub(crate) status: Publisher<ipc::Service, Status, ()>,
    pub(crate) timing: Publisher<ipc::Service, TimingBatch, ()>,
    pub(crate) motor: Option<Publisher<ipc::Service, MotorDuties, ()>>,
    /// `robot/rt_wake`: perception published a pose fix or safety verdict, or started a scan.
    pub(crate) wake: Listener<ipc::Service>,
    pub(crate) _node: Node<ipc::Service>,
}

pub(crate) fn subscriber<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Result<Subscriber<ipc::Service, T, ()>, IoError> {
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

pub(crate) fn open_ports(prefix: &str, with_motor: bool) -> Result<Ports, IoError> {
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

/// [`forward`] for the inputs whose latency is measured, each recorded in the trace with its
/// seq and publish stamp (`stamps`). Returns how many came.
pub(crate) fn forward_traced<T: Channel + Copy + Send>(
    sub: &Subscriber<ipc::Service, T, ()>,
    ring: &mut Producer<T>,
    trace: &mut Tracer,
    input: TracedInput,
    deadline: &NextDeadline,
    stamps: impl Fn(&T) -> (u64, Stamp),
) -> u64 {
    let mut n = 0;
    while let Ok(Some(sample)) = sub.receive() {
        ring.push(*sample);
        let (seq, publish) = stamps(&sample);
        trace.record(input, seq, publish, deadline.get());
        n += 1;
    }
    n
}

impl Ports {
    /// Takes everything received. Cheap when nothing came (one atomic check per subscriber).
    pub(crate) fn receive(&self, r: &mut RelaySide) {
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
        self.receive_inputs(r);
        forward(&self.encoder, &mut r.encoder);
    }

    /// Takes the inputs the cycle must use in the first cycle after their publish: pose fixes,
    /// safety verdicts, commands. What the polls repeat.
    pub(crate) fn receive_inputs(&self, r: &mut RelaySide) {
        let (t, d) = (&mut r.trace, &r.deadline);
        if r.takes_fixes {
            forward_traced(&self.pose_fix, &mut r.pose_fix, t, TracedInput::PoseFix, d, |f: &PoseFix| (f.seq, f.publish_stamp));
            r.safety_seq += forward_traced(&self.safety, &mut r.safety, t, TracedInput::Safety, d, |s: &Safety| (s.seq, s.publish_stamp));
        }
        forward_traced(&self.command, &mut r.command, t, TracedInput::Command, d, |c: &Command| (c.seq, c.stamp));
    }

    /// A refused send (a slow subscriber) is that subscriber's loss, never the cycle's.
    pub(crate) fn send(&self, r: &mut RelaySide) {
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
        let trace = &mut r.trace;
        if let Some(backup) = &mut r.backup_trace {
            while let Some(rec) = backup.pop() {
                trace.absorb(rec);
            }
        }
        while r.timing.pop_with(|t| {
            if trace.dumping() {
                trace.cycles(t.valid_records());
            }
            if let Ok(sample) = self.timing.loan_uninit() {
                let _ = sample.write_payload(*t).send();
            }
        })
        .is_some()
        {}
    }
}
