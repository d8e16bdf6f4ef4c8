//! Driver errors: each names the device path and what went wrong.

use std::path::PathBuf;

/// A connect or stream failure. The driver retries all of them; they are kept for status.
#[derive(Debug, thiserror::Error)]
pub enum LidarError {
    /// The device could not be opened (missing, permissions, not a tty).
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// Device path.
        path: PathBuf,
        /// Why.
        source: serialport::Error,
    },
    /// The device went away (unplugged: EIO, BrokenPipe, ENOENT, ENXIO, ENODEV).
    #[error("{}: device gone: {source}", path.display())]
    Gone {
        /// Device path.
        path: PathBuf,
        /// The I/O error that showed it.
        source: std::io::Error,
    },
    /// Another I/O error.
    #[error("{}: I/O error: {source}", path.display())]
    Io {
        /// Device path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The device answered, but not as a URG (SCIP 2.0) sensor.
    #[error("{}: not a Hokuyo URG (SCIP 2.0) sensor: {reason}", path.display())]
    NotUrg {
        /// Device path.
        path: PathBuf,
        /// What it did instead.
        reason: String,
    },
    /// No reply to a command.
    #[error("{}: no reply to {command} within {timeout_ms} ms", path.display())]
    Timeout {
        /// Device path.
        path: PathBuf,
        /// The command.
        command: String,
        /// How long we waited.
        timeout_ms: u64,
    },
    /// A command was refused.
    #[error("{}: {command} refused with status {status} ({meaning})", path.display())]
    Status {
        /// Device path.
        path: PathBuf,
        /// The command.
        command: String,
        /// The status code.
        status: String,
        /// Its meaning (Spec §9).
        meaning: &'static str,
    },
    /// VV, PP or TM1 did not parse or validate.
    #[error("{}: {what}: {source}", path.display())]
    Info {
        /// Device path.
        path: PathBuf,
        /// Which reply.
        what: &'static str,
        /// Why.
        source: scip2::InfoError,
    },
}

/// True for the errors by which a vanished device shows itself (issue 3: EIO, BrokenPipe,
/// ENOENT; also ENXIO/ENODEV from a USB device that is gone).
pub fn is_gone(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::NotFound | std::io::ErrorKind::UnexpectedEof)
        || matches!(e.raw_os_error(), Some(libc::EIO | libc::ENXIO | libc::ENODEV | libc::EBADF | libc::ENOENT))
}
