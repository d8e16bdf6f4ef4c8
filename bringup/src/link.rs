//! The operator's link to a running system: commands out, state in. The same on the robot and in
//! the simulator — only the run prefix differs.

use anyhow::{Context, Result};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind, PoseFix, Safety, Status, TimedPath, TimingBatch, Truth};
use shared_types::Pose2;

type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// Publishers and subscribers of the operator.
pub struct Link {
    // Ports borrow nothing from the node, but the node must outlive them.
    commands: Publisher<ipc::Service, Command, ()>,
    seq: u64,
    /// `robot/status`.
    pub status: Sub<Status>,
    /// `robot/safety`.
    pub safety: Sub<Safety>,
    /// `robot/path`.
    pub path: Sub<TimedPath>,
    /// `robot/pose_fix`.
    pub pose_fix: Sub<PoseFix>,
    /// `robot/timing`.
    pub timing: Sub<TimingBatch>,
    /// `sim/truth` (only in simulation).
    pub truth: Sub<Truth>,
    /// Wakes rt-loop's relay after a command, so a stop is taken by the next cycle (issue #17).
    rt_wake: Notifier<ipc::Service>,
    _node: Node<ipc::Service>,
}

impl Link {
    /// Opens every channel the operator uses under `prefix`.
    pub fn open(prefix: &str) -> Result<Link> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .context("cannot create the iceoryx2 node")?;
        let commands = open::<_, Command>(&node, prefix)?.publisher_builder().create().context("robot/command publisher")?;
        let rt_wake = shared_types::channels::rt_wake::open(&node, prefix)?.notifier_builder().create().context("robot/rt_wake notifier")?;
        Ok(Link {
            commands,
            rt_wake,
            seq: 0,
            status: open::<_, Status>(&node, prefix)?.subscriber_builder().create().context("robot/status")?,
            safety: open::<_, Safety>(&node, prefix)?.subscriber_builder().create().context("robot/safety")?,
            path: open::<_, TimedPath>(&node, prefix)?.subscriber_builder().create().context("robot/path")?,
            pose_fix: open::<_, PoseFix>(&node, prefix)?.subscriber_builder().create().context("robot/pose_fix")?,
            timing: open::<_, TimingBatch>(&node, prefix)?.subscriber_builder().create().context("robot/timing")?,
            truth: open::<_, Truth>(&node, prefix)?.subscriber_builder().create().context("sim/truth")?,
            _node: node,
        })
    }

    /// Sends one command.
    pub fn send(&mut self, kind: CommandKind, pose_in_map: Pose2) -> Result<()> {
        self.seq += 1;
        self.send_command(Command::new(kind, pose_in_map, self.seq))
    }

    /// Sends one teleop command: drive at `linear_mps`, `angular_radps` (issue 12).
    pub fn send_teleop(&mut self, linear_mps: f64, angular_radps: f64) -> Result<()> {
        self.seq += 1;
        self.send_command(Command::teleop(linear_mps, angular_radps, self.seq))
    }

    fn send_command(&mut self, command: Command) -> Result<()> {
        self.commands.loan_uninit()?.write_payload(command).send().context("cannot send on robot/command")?;
        // Unheard, the relay's own 1 ms tick still takes the command.
        let _ = self.rt_wake.notify();
        Ok(())
    }
}

/// Drains a subscriber, calling `each` on every sample, oldest first.
pub fn drain<T: std::fmt::Debug + ZeroCopySend>(sub: &Sub<T>, mut each: impl FnMut(&T)) -> Result<()> {
    while let Some(sample) = sub.receive()? {
        each(sample.payload());
    }
    Ok(())
}

/// The newest sample of a latest-value channel, if any arrived.
pub fn latest<T: std::fmt::Debug + ZeroCopySend + Copy>(sub: &Sub<T>) -> Result<Option<T>> {
    let mut newest = None;
    drain(sub, |v| newest = Some(*v))?;
    Ok(newest)
}
