//! The server thread: owns the iceoryx2 ports (they are made on the thread that uses them), drains
//! the taps into the bus every few milliseconds, tells clients the robot's clock, and sends the
//! commands the listener accepted. The SDK runs the WebSocket side on its own tokio threads.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::websocket::{Capability, ChannelView, Client, ClientChannel, ServerListener, Status};
use foxglove::WebSocketServer;
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind};
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

use super::client::{to_command, TopicRoles};
use super::{check_listen, LiveError, LiveOptions};
use crate::record::bus::{Bus, Latch};
use crate::record::{taps::Taps, write_static, RecordError};

/// Pause between drains of all subscribers.
const DRAIN_EVERY: Duration = Duration::from_millis(5);
/// How often clients are told the robot's time (the Time capability: our stamps are
/// CLOCK_MONOTONIC, not wall time, so the client's clock must follow ours).
const TIME_EVERY: Duration = Duration::from_millis(50);

/// A running live server; [`LiveHandle::stop`] ends it (dropping it does too).
pub struct LiveHandle {
    stop: Arc<AtomicBool>,
    port: u16,
    thread: Option<JoinHandle<Result<u64, LiveError>>>,
}

impl LiveHandle {
    /// The TCP port it listens on (useful with port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// False once the server thread ended (after an error); `stop` then returns it.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops serving; returns the commands sent on behalf of clients.
    pub fn stop(mut self) -> Result<u64, LiveError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<u64, LiveError> {
        self.stop.store(true, Ordering::SeqCst);
        let thread = self.thread.take().ok_or_else(|| LiveError::Thread("already stopped".into()))?;
        thread.join().map_err(|e| LiveError::Thread(format!("{e:?}")))?
    }
}

impl Drop for LiveHandle {
    fn drop(&mut self) {
        if self.thread.is_some() {
            if let Err(e) = self.finish() {
                tracing::warn!("foxglove: {e}");
            }
        }
    }
}

/// Starts serving the channels under `prefix`. Returns once the server listens and every
/// subscriber exists.
pub fn start(prefix: &str, options: LiveOptions) -> Result<LiveHandle, LiveError> {
    check_listen(options.listen)?;
    let grid = match &options.record.map_yaml {
        Some(yaml) => Some(shared_types::map::load_map(yaml).map_err(|e| LiveError::Map { path: yaml.clone(), reason: e.to_string() })?.1),
        None => None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<u16, LiveError>>(1);
    let (prefix, thread_stop) = (prefix.to_string(), stop.clone());
    let thread = std::thread::Builder::new()
        .name("foxglove".into())
        .spawn(move || serve(&prefix, &options, grid, &thread_stop, ready_tx))
        .map_err(|e| LiveError::Thread(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(port)) => Ok(LiveHandle { stop, port, thread: Some(thread) }),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(match thread.join() {
            Ok(Err(e)) => e,
            other => LiveError::Thread(format!("{other:?}")),
        }),
    }
}

/// What the server's listener hands to the server thread.
type Accepted = (CommandKind, Pose2);

struct Listener {
    roles: TopicRoles,
    grid: Option<Arc<OccupancyGrid>>,
    accepted: Mutex<mpsc::Sender<Accepted>>,
    latch: Latch,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        // The map and the static transform are published once; a late viewer gets them now.
        if let Some(sink) = client.sink_id() {
            self.latch.replay(channel.id(), sink);
        }
    }

    fn on_client_advertise(&self, _client: Client, channel: &ClientChannel) {
        let known = self.roles.kind_of(&channel.topic).is_some();
        tracing::info!(topic = %channel.topic, schema = %channel.schema_name, encoding = %channel.encoding, known, "foxglove: client advertises");
    }

    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        let verdict = if channel.encoding != "json" {
            Err(format!("encoding `{}` is not accepted (this server takes json)", channel.encoding))
        } else {
            to_command(&self.roles, &channel.topic, payload, self.grid.as_deref())
        };
        match verdict {
            Ok((kind, pose)) => {
                tracing::info!(topic = %channel.topic, ?kind, x = pose.x, y = pose.y, theta = pose.theta, "foxglove: client command accepted");
                let sent = self.accepted.lock().map(|tx| tx.send((kind, pose)).is_ok()).unwrap_or(false);
                let note = if sent { format!("{kind:?} ({:.3}, {:.3}, {:.3} rad) sent", pose.x, pose.y, pose.theta) } else { "server stopping; not sent".into() };
                client.send_status(Status::info(note));
            }
            Err(reason) => {
                tracing::warn!(topic = %channel.topic, "foxglove: client message refused: {reason}");
                client.send_status(Status::warning(format!("{}: refused: {reason}", channel.topic)));
            }
        }
    }
}

fn serve(prefix: &str, options: &LiveOptions, grid: Option<OccupancyGrid>, stop: &AtomicBool, ready: mpsc::SyncSender<Result<u16, LiveError>>) -> Result<u64, LiveError> {
    let (accepted_tx, accepted_rx) = mpsc::channel::<Accepted>();
    let setup = || -> Result<_, LiveError> {
        let mut bus = Bus::new();
        let taps = Taps::open(prefix, &mut bus)?;
        write_static(&mut bus, &options.record)?;
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| RecordError::Channel { channel: "node".into(), reason: format!("{e:?}") })?;
        let command_error = |reason: String| RecordError::Channel { channel: "robot/command".into(), reason };
        let commands = open::<ipc::Service, Command>(&node, prefix)
            .map_err(|e| command_error(e.to_string()))?
            .publisher_builder()
            .create()
            .map_err(|e| command_error(format!("cannot publish: {e:?}")))?;
        let listener = Listener {
            roles: TopicRoles { goal_topics: options.goal_topics.clone(), pose_topics: options.pose_topics.clone() },
            grid: grid.map(Arc::new),
            accepted: Mutex::new(accepted_tx),
            latch: bus.latch(),
        };
        let addr = options.listen;
        let server = WebSocketServer::new()
            .name(format!("robot {}", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .context(bus.context())
            .capabilities([Capability::ClientPublish, Capability::Time])
            .supported_encodings(["json"])
            // Foxglove's 3D panel offers its publish tool only for a ROS data-source profile, which
            // it takes from this key; "humble" makes it ROS 2 (it then publishes JSON, above).
            .server_info(HashMap::from([("ROS_DISTRO".to_string(), "humble".to_string()), ("robot_prefix".to_string(), prefix.to_string())]))
            .listener(Arc::new(listener))
            .start_blocking()
            .map_err(|e| LiveError::Server { addr, reason: e.to_string() })?;
        Ok((bus, taps, node, commands, server))
    };
    let (mut bus, mut taps, _node, commands, server) = match setup() {
        Ok(parts) => parts,
        Err(e) => {
            let _ = ready.send(Err(e));
            return Err(LiveError::Thread("setup failed".into()));
        }
    };
    let _ = ready.send(Ok(server.port()));
    tracing::info!("foxglove: serving prefix `{prefix}` on ws://{}:{}", options.listen.ip(), server.port());
    let (mut seq, mut sent) = (0u64, 0u64);
    let mut last_time = Instant::now() - TIME_EVERY;
    let result = loop {
        if stop.load(Ordering::SeqCst) {
            break Ok(sent);
        }
        if let Err(e) = taps.drain(&mut bus) {
            break Err(e.into());
        }
        while let Ok((kind, pose)) = accepted_rx.try_recv() {
            seq += 1;
            let command = Command::new(kind, pose, seq);
            match commands.loan_uninit().map_err(|e| format!("{e:?}")).and_then(|s| s.write_payload(command).send().map_err(|e| format!("{e:?}"))) {
                Ok(_) => sent += 1,
                Err(e) => tracing::warn!("foxglove: cannot send {kind:?} on robot/command: {e}"),
            }
        }
        if last_time.elapsed() >= TIME_EVERY {
            server.broadcast_time(Stamp::now().nanos);
            last_time = Instant::now();
        }
        std::thread::sleep(DRAIN_EVERY);
    };
    server.stop().wait_blocking();
    result
}
