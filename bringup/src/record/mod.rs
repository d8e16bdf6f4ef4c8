//! The recorder: subscribes to every channel of ARCHITECTURE.md's table and writes one MCAP file
//! (`schemas.rs`, `encode/`, one file per publisher; the topics are Foxglove SDK channels on a `bus.rs`, the file is the
//! SDK's MCAP writer in `sink.rs`; the live server in `crate::foxglove` reads the same kind of
//! bus). It runs on its own thread in the operator tool, never in a real-time process; the
//! channels overwrite their oldest sample when a subscriber falls behind, so a slow recorder
//! loses samples but can never block a publisher. It drains every few milliseconds, far inside
//! the smallest buffer's time (odometry: 512 samples = 0.5 s at 1 kHz).

pub mod bus;
mod cli;
pub mod encode;
mod map;
pub mod plot;
pub mod schemas;
mod sink;
pub mod taps;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::{Pose2, Stamp};

pub use cli::{record_command, RecordArgs};

/// How often the current chunk is closed and flushed: what a crash can lose at most.
const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// Pause between drains of all subscribers.
const DRAIN_EVERY: Duration = Duration::from_millis(2);

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created, written or read.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The MCAP writer refused.
    #[error("{}: MCAP {what}: {reason}", path.display())]
    Mcap {
        /// The recording.
        path: PathBuf,
        /// What was being written.
        what: String,
        /// The writer's reason.
        reason: String,
    },
    /// A message could not be turned into JSON.
    #[error("{topic}: cannot encode: {reason}")]
    Encode {
        /// The topic.
        topic: String,
        /// serde_json's reason.
        reason: String,
    },
    /// iceoryx2 refused a node, a service or a subscriber, or a receive failed.
    #[error("channel {channel}: {reason}")]
    Channel {
        /// The channel (service name without prefix), or `node`.
        channel: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A config file or the map could not be loaded.
    #[error("{0}")]
    Config(String),
    /// The recorder thread ended without a result (it panicked).
    #[error("the recorder thread died: {0}")]
    Thread(String),
}

/// What else goes into the recording besides the channels.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    /// Files attached as they are: (name in the recording, path).
    pub attachments: Vec<(String, PathBuf)>,
    /// A map_server YAML written once as `robot/map` (`foxglove.Grid`).
    pub map_yaml: Option<PathBuf>,
    /// The laser's mount pose in `base`, written once as the `tf` base → laser (identity if unset).
    pub base_from_laser: Option<Pose2>,
    /// Extra entries of the `recording` metadata record (scenario name, …).
    pub metadata: BTreeMap<String, String>,
}

impl RecordOptions {
    /// Everything from a config directory: `robot.toml`, `rt-loop.toml`, `perception.toml`
    /// (see [`RecordOptions::from_config_files`]).
    pub fn from_config_dir(dir: &Path) -> Result<RecordOptions, RecordError> {
        RecordOptions::from_config_files(&dir.join("robot.toml"), &dir.join("rt-loop.toml"), &dir.join("perception.toml"))
    }

    /// The three config files attached (as `configs/<file name>`); the map from perception's
    /// `[map] yaml` (its YAML and image attached too) and the laser mount from the robot config.
    /// A missing or bad file is an error naming it.
    pub fn from_config_files(robot: &Path, rt_loop: &Path, perception: &Path) -> Result<RecordOptions, RecordError> {
        let mut options = RecordOptions::default();
        for file in [robot, rt_loop, perception] {
            let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            options.attachments.push((format!("configs/{name}"), file.to_path_buf()));
        }
        let robot_cfg: RobotConfig = config::load(robot).map_err(|e| RecordError::Config(e.to_string()))?;
        options.base_from_laser = Some(robot_cfg.laser.base_from_laser());
        let perception_cfg: PerceptionConfig = config::load(perception).map_err(|e| RecordError::Config(e.to_string()))?;
        options.set_map(&perception_cfg.map_yaml(perception.parent().unwrap_or(Path::new("."))));
        Ok(options)
    }

    /// Records `yaml` as the map (replacing any other) and attaches it with its image.
    pub fn set_map(&mut self, yaml: &Path) {
        self.attachments.retain(|(name, _)| !name.starts_with("map/"));
        let file_name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        self.attachments.push((format!("map/{}", file_name(yaml)), yaml.to_path_buf()));
        if let Ok(text) = std::fs::read_to_string(yaml) {
            // The image is attached when the YAML names one that exists; load_map reports the rest.
            if let Some(image) = text.lines().find_map(|l| l.trim().strip_prefix("image:")) {
                let image = yaml.parent().unwrap_or(Path::new(".")).join(image.trim().trim_matches('"'));
                if image.is_file() {
                    self.attachments.push((format!("map/{}", file_name(&image)), image));
                }
            }
        }
        self.map_yaml = Some(yaml.to_path_buf());
    }
}

/// What a finished recording holds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordStats {
    /// The file.
    pub path: PathBuf,
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages per topic (service name without prefix, plus `robot/map` and `tf`).
    pub per_topic: BTreeMap<String, u64>,
    /// Wall time recorded, seconds.
    pub duration_s: f64,
}

/// A running recorder; [`RecorderHandle::stop`] finishes the file. Dropping the handle stops
/// and finishes it too (so an early `?` in the caller still leaves a complete recording).
pub struct RecorderHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RecordStats, RecordError>>>,
}

impl RecorderHandle {
    /// Drains what is left, writes the summary and footer, and returns the counts.
    pub fn stop(mut self) -> Result<RecordStats, RecordError> {
        self.finish()
    }

    /// False once the recorder thread has ended (after an error); `stop` then returns it.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    fn finish(&mut self) -> Result<RecordStats, RecordError> {
        self.stop.store(true, Ordering::SeqCst);
        let thread = self.thread.take().ok_or_else(|| RecordError::Thread("already stopped".into()))?;
        thread.join().map_err(|e| RecordError::Thread(format!("{e:?}")))?
    }
}

impl Drop for RecorderHandle {
    fn drop(&mut self) {
        if self.thread.is_some() {
            if let Err(e) = self.finish() {
                tracing::warn!("recorder: {e}");
            }
        }
    }
}

/// Starts recording every channel under `prefix` into `path` (created or truncated). Returns once
/// every subscriber exists, so what is published after this returns is recorded.
pub fn start(prefix: &str, path: &Path, options: RecordOptions) -> Result<RecorderHandle, RecordError> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<(), RecordError>>(1);
    let (prefix, path, thread_stop) = (prefix.to_string(), path.to_path_buf(), stop.clone());
    // iceoryx2's ipc ports are made on the thread that uses them.
    let thread = std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || record_loop(&prefix, &path, &options, &thread_stop, ready_tx))
        .map_err(|e| RecordError::Thread(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(RecorderHandle { stop, thread: Some(thread) }),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(match thread.join() {
            Ok(Err(e)) => e,
            other => RecordError::Thread(format!("{other:?}")),
        }),
    }
}

fn record_loop(
    prefix: &str,
    path: &Path,
    options: &RecordOptions,
    stop: &AtomicBool,
    ready: mpsc::SyncSender<Result<(), RecordError>>,
) -> Result<RecordStats, RecordError> {
    let setup = || -> Result<_, RecordError> {
        let mut bus = bus::Bus::new();
        let file = sink::McapFile::create(path, &bus)?;
        let taps = taps::Taps::open(prefix, &mut bus)?;
        write_file_static(&file, prefix, options)?;
        write_static(&mut bus, options)?;
        file.flush()?;
        Ok((bus, file, taps))
    };
    let (mut bus, file, mut taps) = match setup() {
        Ok(parts) => parts,
        Err(e) => {
            // start() reports it; the thread's own result is then not read.
            let _ = ready.send(Err(e));
            return Err(RecordError::Thread("setup failed".into()));
        }
    };
    let _ = ready.send(Ok(()));
    let started = Instant::now();
    let mut last_flush = Instant::now();
    loop {
        // Read the flag first: everything published before stop() is drained once more.
        let stopping = stop.load(Ordering::SeqCst);
        taps.drain(&mut bus)?;
        if stopping {
            taps.flush(&mut bus)?;
            break;
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            taps.flush(&mut bus)?;
            file.flush()?;
            last_flush = Instant::now();
        }
        std::thread::sleep(DRAIN_EVERY);
    }
    let stats = RecordStats {
        path: path.to_path_buf(),
        messages: bus.messages(),
        per_topic: taps.counts(),
        duration_s: started.elapsed().as_secs_f64(),
    };
    file.finish()?;
    Ok(stats)
}

/// The recording's metadata and attachments.
fn write_file_static(sink: &sink::McapFile, prefix: &str, options: &RecordOptions) -> Result<(), RecordError> {
    let mut meta = options.metadata.clone();
    meta.insert("prefix".into(), prefix.to_string());
    meta.insert("start_monotonic_ns".into(), Stamp::now().nanos.to_string());
    meta.insert("clock".into(), "CLOCK_MONOTONIC ns; log_time = the message's own stamp".into());
    meta.insert("recorder".into(), concat!("robot ", env!("CARGO_PKG_VERSION")).into());
    sink.metadata("recording", meta)?;
    for (name, file) in &options.attachments {
        sink.attach(name, file)?;
    }
    Ok(())
}

/// The map grid and the static base → laser transform, latched for viewers that come later.
pub fn write_static(bus: &mut bus::Bus, options: &RecordOptions) -> Result<(), RecordError> {
    let now = Stamp::now();
    if let Some(yaml) = &options.map_yaml {
        let (_, grid) = shared_types::map::load_map(yaml).map_err(|e| RecordError::Config(e.to_string()))?;
        let topic = bus.add_topic("robot/map", "foxglove.Grid", &schemas::grid(), BTreeMap::new())?;
        bus.write_latched(topic, "map", now, &map::grid_message(&grid, now))?;
    }
    let laser = options.base_from_laser.unwrap_or_default();
    let tf = bus.add_topic("tf", "foxglove.FrameTransform", &schemas::frame_transform(), BTreeMap::new())?;
    // Stamped at the start (not at zero, which would stretch a viewer's timeline back to boot).
    bus.write_latched(tf, "base_from_laser", now, &encode::frame_transform(now, "base", "laser", laser))?;
    Ok(())
}
