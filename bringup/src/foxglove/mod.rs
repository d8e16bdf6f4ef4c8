//! The live Foxglove server: every channel under a run prefix, as the recorder writes it (same
//! topics, schemas and JSON encoding, from the same taps — `crate::record`), served over the
//! Foxglove WebSocket protocol by the official SDK, so Foxglove's app connects to
//! `ws://ROBOT:8765` and shows the robot live. Poses a client publishes on the goal or
//! initial-pose topics become `robot/command` commands after the checks in `client.rs`.
//!
//! Security: the SDK's server has no way to check a token (no hook on the HTTP upgrade, no
//! authentication message in the protocol), so it listens on loopback only and refuses to start on
//! any other address; reach it from another machine through an SSH tunnel
//! (`ssh -L 8765:127.0.0.1:8765 robot`), which authenticates for it.

mod cli;
pub mod client;
mod server;

use std::net::SocketAddr;
use std::path::PathBuf;

pub use cli::{foxglove_command, FoxgloveArgs};
pub use server::start;

use crate::record::RecordOptions;

/// The default listen address: Foxglove's own default port, loopback only.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";

/// Why the live server failed.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not loopback, and the server cannot check a token.
    #[error(
        "refusing to listen on {0}: the Foxglove server cannot check a token, so it only listens on loopback \
         (127.0.0.1 or ::1); from another machine use an SSH tunnel: ssh -L 8765:127.0.0.1:8765 <robot>"
    )]
    NotLoopback(SocketAddr),
    /// The SDK could not start the server (port in use, …).
    #[error("cannot start the Foxglove server on {addr}: {reason}")]
    Server {
        /// The address.
        addr: SocketAddr,
        /// The SDK's reason.
        reason: String,
    },
    /// The map could not be loaded.
    #[error("map {}: {reason}", path.display())]
    Map {
        /// The map YAML.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A channel, the topics or the command publisher failed.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// The server thread ended without a result.
    #[error("the Foxglove server thread died: {0}")]
    Thread(String),
}

/// What the live server serves and accepts.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Where to listen (loopback only).
    pub listen: SocketAddr,
    /// Client topics whose poses become goals.
    pub goal_topics: Vec<String>,
    /// Client topics whose poses become initial poses.
    pub pose_topics: Vec<String>,
    /// The map (published as `robot/map`, and what client poses are checked against) and the
    /// laser mount, as the recorder takes them.
    pub record: RecordOptions,
}

impl LiveOptions {
    /// Loopback `listen`, the 3D panel's default goal and pose topics plus Nav2's `/goal_pose`.
    pub fn new(listen: SocketAddr, record: RecordOptions) -> LiveOptions {
        LiveOptions {
            listen,
            goal_topics: vec!["/move_base_simple/goal".into(), "/goal_pose".into()],
            pose_topics: vec!["/initialpose".into()],
            record,
        }
    }
}

/// Refuses any address but loopback (see the module doc).
pub fn check_listen(addr: SocketAddr) -> Result<(), LiveError> {
    if addr.ip().is_loopback() {
        Ok(())
    } else {
        Err(LiveError::NotLoopback(addr))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_addresses_are_served() {
        for ok in ["127.0.0.1:8765", "[::1]:8765", "127.0.0.1:0"] {
            assert!(check_listen(ok.parse().unwrap()).is_ok(), "{ok}");
        }
        for refused in ["0.0.0.0:8765", "192.168.1.20:8765", "[::]:8765"] {
            let error = check_listen(refused.parse().unwrap()).unwrap_err().to_string();
            assert!(error.contains(refused) && error.contains("cannot check a token") && error.contains("ssh -L"), "{error}");
        }
    }
}
