//! The console's link to the robot: one thread owns the iceoryx2 node and every port (as the
//! recorder's taps do), drains the channels every 10 ms, sends the commands the server passes it,
//! and broadcasts decimated frames. The broadcast ring is bounded: a client that falls behind
//! loses frames (it is told how many), it never holds anything up.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind, Odometry, PoseFix, Safety, ScanRecord, Status, TimedPath, TimingBatch, Truth};
use shared_types::{Pose2, RunState, Stamp};
use tokio::sync::{broadcast, oneshot};

use super::frames::{self, push_bounded, Live, RunStart};
use crate::link::{drain, latest};

/// Frames the broadcast ring holds; a client further behind skips the oldest.
pub const RING_FRAMES: usize = 32;
/// `state` frames are sent every this many polls (10 ms each): 25 Hz.
const STATE_EVERY_POLLS: u32 = 4;
/// Loop wake samples kept for the p99 (4 s at 1 kHz).
const WAKE_WINDOW: usize = 4000;
/// Scan → pose fix samples kept for the p99 (10 s of scans).
const FIX_WINDOW: usize = 100;

/// A command for the hub to send, and where to answer with its sequence number.
pub struct Outgoing {
    /// What to send.
    pub kind: CommandKind,
    /// Its pose in `map`.
    pub pose_in_map: Pose2,
    /// The answer: the command's sequence number, or why it could not be sent.
    pub reply: oneshot::Sender<Result<u64, String>>,
}

/// What the hub and the server share.
pub struct Shared {
    /// Live frames for every connected page.
    pub frames: broadcast::Sender<Arc<str>>,
    /// The newest `path`, `state` and `summary` frames, for a page that connects later.
    pub last_path: Mutex<Option<Arc<str>>>,
    /// See `last_path`.
    pub last_state: Mutex<Option<Arc<str>>>,
    /// See `last_path`.
    pub last_summary: Mutex<Option<Arc<str>>>,
    /// The robot's pose now (for the reachability check of a goal).
    pub robot_pose: Mutex<Option<Pose2>>,
    /// Frames not delivered to slow clients, summed over clients.
    pub dropped_frames: AtomicU64,
    /// Set to stop the hub thread.
    pub stop: AtomicBool,
}

/// Locks a mutex that a panicked holder may have poisoned: the data is plain values.
pub fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Shared {
    /// Nothing seen yet.
    pub fn new() -> Arc<Shared> {
        let (frames, _) = broadcast::channel(RING_FRAMES);
        Arc::new(Shared {
            frames,
            last_path: Mutex::new(None),
            last_state: Mutex::new(None),
            last_summary: Mutex::new(None),
            robot_pose: Mutex::new(None),
            dropped_frames: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        })
    }

    fn publish(&self, frame: String, keep: Option<&Mutex<Option<Arc<str>>>>) {
        let frame: Arc<str> = frame.into();
        if let Some(slot) = keep {
            *lock(slot) = Some(frame.clone());
        }
        // No receiver is not an error: nobody is watching.
        let _ = self.frames.send(frame);
    }
}

type Sub<T> = Subscriber<ipc::Service, T, ()>;

struct Ports {
    commands: Publisher<ipc::Service, Command, ()>,
    /// Wakes rt-loop's relay after a command (issue #17).
    rt_wake: iceoryx2::port::notifier::Notifier<ipc::Service>,
    odometry: Sub<Odometry>,
    status: Sub<Status>,
    safety: Sub<Safety>,
    pose_fix: Sub<PoseFix>,
    path: Sub<TimedPath>,
    timing: Sub<TimingBatch>,
    scan: Sub<ScanRecord>,
    truth: Sub<Truth>,
    // Ports borrow nothing from the node, but the node must outlive them.
    _node: Node<ipc::Service>,
}

impl Ports {
    fn open(prefix: &str) -> Result<Ports> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .context("cannot create the iceoryx2 node")?;
        Ok(Ports {
            commands: open::<_, Command>(&node, prefix)?.publisher_builder().create().context("robot/command publisher")?,
            rt_wake: shared_types::channels::rt_wake::open(&node, prefix)?.notifier_builder().create().context("robot/rt_wake notifier")?,
            odometry: open::<_, Odometry>(&node, prefix)?.subscriber_builder().create().context("robot/odometry")?,
            status: open::<_, Status>(&node, prefix)?.subscriber_builder().create().context("robot/status")?,
            safety: open::<_, Safety>(&node, prefix)?.subscriber_builder().create().context("robot/safety")?,
            pose_fix: open::<_, PoseFix>(&node, prefix)?.subscriber_builder().create().context("robot/pose_fix")?,
            path: open::<_, TimedPath>(&node, prefix)?.subscriber_builder().create().context("robot/path")?,
            timing: open::<_, TimingBatch>(&node, prefix)?.subscriber_builder().create().context("robot/timing")?,
            scan: open::<_, ScanRecord>(&node, prefix)?.subscriber_builder().create().context("robot/scan")?,
            truth: open::<_, Truth>(&node, prefix)?.subscriber_builder().create().context("sim/truth")?,
            _node: node,
        })
    }
}

/// Starts the hub thread on `prefix`; returns once its ports are open (or why they are not).
pub fn spawn(prefix: &str, base_from_laser: Pose2, shared: Arc<Shared>, commands: Receiver<Outgoing>) -> Result<std::thread::JoinHandle<()>> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<()>>();
    let prefix = prefix.to_string();
    let handle = std::thread::Builder::new().name("console-ipc".into()).spawn(move || {
        // iceoryx2 ports stay on the thread that made them.
        let ports = match Ports::open(&prefix) {
            Ok(ports) => {
                let _ = ready_tx.send(Ok(()));
                ports
            }
            Err(e) => {
                let _ = ready_tx.send(Err(e));
                return;
            }
        };
        if let Err(e) = run(&ports, base_from_laser, &shared, &commands) {
            tracing::error!("console: the robot link failed: {e:#}");
        }
    })?;
    ready_rx.recv().context("the console's ipc thread died while opening its ports")??;
    Ok(handle)
}

fn run(ports: &Ports, base_from_laser: Pose2, shared: &Shared, commands: &Receiver<Outgoing>) -> Result<()> {
    let mut live = Live::default();
    let mut seq = 0u64;
    let mut polls = 0u32;
    let mut run_start: Option<RunStart> = None;
    let mut driven_m = 0.0;
    let mut last_state: Option<RunState> = None;
    while !shared.stop.load(Ordering::Relaxed) {
        loop {
            match commands.try_recv() {
                Ok(out) => {
                    seq += 1;
                    let command = Command::new(out.kind, out.pose_in_map, seq);
                    let sent = ports
                        .commands
                        .loan_uninit()
                        .map_err(|e| format!("cannot loan a robot/command sample: {e:?}"))
                        .and_then(|s| s.write_payload(command).send().map_err(|e| format!("cannot send on robot/command: {e:?}")));
                    if sent.is_ok() {
                        // Unheard, the relay's own 1 ms tick still takes the command.
                        let _ = ports.rt_wake.notify();
                    }
                    let _ = out.reply.send(sent.map(|_| seq));
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return Ok(()),
            }
        }
        let previous_pose = live.truth.map(|t| t.pose_in_map).or(live.robot_pose());
        drain(&ports.odometry, |o| live.odometry = Some((o.stamp, o.pose_in_map)))?;
        if let Some(s) = latest(&ports.status)? {
            live.status = Some(s);
        }
        if let Some(s) = latest(&ports.safety)? {
            live.safety = Some(s);
        }
        if let Some(t) = latest(&ports.truth)? {
            live.truth = Some(t);
        }
        drain(&ports.pose_fix, |f| {
            if !f.scan_received_stamp.is_zero() {
                push_bounded(&mut live.scan_to_fix_ms, [f.publish_stamp.secs_since(f.scan_received_stamp) * 1e3], FIX_WINDOW);
            }
            live.pose_fix = Some(*f);
        })?;
        drain(&ports.timing, |batch| {
            let wakes = batch.valid_records().iter().map(|r| r.wake.nanos.saturating_sub(r.deadline.nanos) as f64 / 1e3);
            push_bounded(&mut live.wake_us, wakes, WAKE_WINDOW);
        })?;
        drain(&ports.path, |p| {
            if p.check().is_ok() && !live.plan_ids.contains(&p.plan_id) {
                live.plan_ids.push(p.plan_id);
                shared.publish(frames::path(p), Some(&shared.last_path));
            }
        })?;
        drain(&ports.scan, |s| shared.publish(frames::scan(s, base_from_laser), None))?;
        *lock(&shared.robot_pose) = live.robot_pose();

        // The run summary: from the first moving state to Done. A fault is not the end of a run
        // (the operator resets and starts again), so the distance and time go on across it.
        let now = Stamp::now();
        let state = live.run_state();
        if let (true, Some(before), Some(pose)) = (run_start.is_some(), previous_pose, live.truth.map(|t| t.pose_in_map).or(live.robot_pose())) {
            driven_m += before.distance_to(&pose);
        }
        if state.is_some_and(RunState::is_moving) && run_start.is_none() {
            let status = live.status.unwrap_or_default();
            run_start = Some(RunStart { stamp: now, collisions: live.truth.map_or(0, |t| t.collisions), overruns: status.overruns, plans: live.plan_ids.len() });
            driven_m = 0.0;
            *lock(&shared.last_summary) = None;
        }
        if state != last_state && state == Some(RunState::Done) {
            if let (Some(run), Some(end)) = (run_start.take(), state) {
                shared.publish(frames::summary(&live, &run, driven_m, end, now), Some(&shared.last_summary));
            }
        }
        last_state = state;
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(STATE_EVERY_POLLS) {
            shared.publish(live.state(now), Some(&shared.last_state));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}
