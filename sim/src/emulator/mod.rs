//! The URG-04LX(-UG01) emulator: SCIP 2.0 on a pseudo-terminal, byte-faithful (issue 3,
//! scip2.md). The protocol is the shared `scip2` codec; this module adds the sensor's state
//! ([`responder`]), its clock and scan timing ([`serve`]), fault injection ([`faults`]) and the pty
//! with its symlink ([`pty`]).
//!
//! ```no_run
//! use sim::emulator::{Emulator, EmulatorConfig, FixedSource};
//! let handle = Emulator::start(EmulatorConfig::new("/tmp/lidar"), Box::new(FixedSource::uniform(1000)))?;
//! // point the driver at handle.link_path() …
//! let counters = handle.stop()?;
//! # Ok::<(), sim::emulator::EmulatorError>(())
//! ```

pub mod config;
pub mod faults;
pub mod pty;
pub mod replay;
pub mod responder;
pub mod serve;
pub mod source;

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

pub use config::{EmulatorConfig, FaultConfig, Model, TimedFault};
pub use replay::CarmenReplay;
pub use responder::Responder;
pub use source::{FixedSource, PatternSource, RangeSource, STEPS, STEP_PERIOD_S};

/// What the emulator served and injected so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmulatorCounters {
    /// Request lines handled.
    pub commands: u64,
    /// Scans taken from the source.
    pub scans_measured: u64,
    /// Scan replies (GD/GS/MD/MS data) queued.
    pub scan_replies: u64,
    /// Lines with one byte corrupted.
    pub lines_corrupted: u64,
    /// Lines dropped.
    pub lines_dropped: u64,
    /// Stalls that ended.
    pub stalls: u64,
    /// Unplugs.
    pub unplugs: u64,
    /// Replugs.
    pub replugs: u64,
    /// Bytes written to the pty.
    pub bytes_sent: u64,
    /// Bytes discarded: older scans dropped for the newest while nobody read, everything
    /// unread when the last client closed the tty, replies beyond the queue's limit.
    pub bytes_discarded: u64,
    /// The source returned false (no more scans).
    pub source_ended: bool,
    /// Host time of the last replug (zero if never).
    pub replugged_at: shared_types::Stamp,
}

/// The emulator could not start or failed while running.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// A config value is invalid.
    #[error("emulator config: {0}")]
    Config(String),
    /// The pty could not be opened.
    #[error("emulator pty: {0}")]
    Pty(std::io::Error),
    /// The symlink could not be written.
    #[error("emulator symlink {}: {source}", path.display())]
    Symlink {
        /// The link path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The serving thread could not start, or stopped with an error.
    #[error("emulator thread: {0}")]
    Thread(String),
}

/// Starts emulators.
#[derive(Debug)]
pub struct Emulator;

impl Emulator {
    /// Opens a pty, links `config.link_path` to it and serves SCIP 2.0 from `source` on a thread
    /// until the handle is stopped or dropped.
    pub fn start(config: EmulatorConfig, source: Box<dyn RangeSource>) -> Result<EmulatorHandle, EmulatorError> {
        config.check().map_err(EmulatorError::Config)?;
        let pty = pty::Pty::open().map_err(EmulatorError::Pty)?;
        pty::replace_symlink(pty.slave_path(), &config.link_path).map_err(|source| EmulatorError::Symlink { path: config.link_path.clone(), source })?;
        let shared = Arc::new(serve::Shared::default());
        *shared.slave_path.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(pty.slave_path().to_path_buf());
        let (tx, rx) = mpsc::channel();
        let link_path = config.link_path.clone();
        let thread_shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("lidar-emulator".into())
            .spawn(move || serve::run(config, source, pty, thread_shared, rx))
            .map_err(|e| EmulatorError::Thread(e.to_string()))?;
        Ok(EmulatorHandle { link_path, shared, controls: tx, thread: Some(thread) })
    }
}

/// A running emulator. Dropping it stops the emulator and removes the symlink.
#[derive(Debug)]
pub struct EmulatorHandle {
    link_path: PathBuf,
    shared: Arc<serve::Shared>,
    controls: mpsc::Sender<serve::Control>,
    thread: Option<JoinHandle<()>>,
}

impl EmulatorHandle {
    /// The symlink the driver should open.
    pub fn link_path(&self) -> &Path {
        &self.link_path
    }

    /// The current pty slave (`/dev/pts/N`); None while unplugged.
    pub fn slave_path(&self) -> Option<PathBuf> {
        self.shared.slave_path.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone()
    }

    /// What was served and injected so far.
    pub fn counters(&self) -> EmulatorCounters {
        *self.shared.counters.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Unplugs now (pty closed, symlink removed) and replugs on a new pty after `duration`.
    pub fn unplug_for(&self, duration: Duration) {
        let _ = self.controls.send(serve::Control::Unplug(duration));
    }

    /// Goes silent (reads, answers and sends nothing) for `duration`.
    pub fn stall_for(&self, duration: Duration) {
        let _ = self.controls.send(serve::Control::Stall(duration));
    }

    /// Stops the emulator, removes the symlink, and returns the final counters (or the error that
    /// ended the serving thread).
    pub fn stop(mut self) -> Result<EmulatorCounters, EmulatorError> {
        self.join()?;
        Ok(self.counters())
    }

    fn join(&mut self) -> Result<(), EmulatorError> {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().map_err(|_| EmulatorError::Thread("serving thread panicked".into()))?;
        }
        match self.shared.error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take() {
            Some(e) => Err(EmulatorError::Thread(e)),
            None => Ok(()),
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        let _ = self.join();
    }
}
