//! Everything two processes must agree on, and nothing else (no algorithms):
//! the iceoryx2 channel payloads with their service names and limits, the one
//! monotonic clock, the typed configuration, map_server maps and CARMEN logs.
//!
//! See `ARCHITECTURE.md` at the repository root for the process picture.

pub mod carmen;
pub mod carmen_log;
pub mod channel;
pub mod channels;
pub mod cli;
pub mod config;
pub mod geometry;
pub mod map;
pub mod run_state;
pub mod stamp;
pub mod stats;
pub mod stop_signal;

pub use channel::{Channel, ChannelSpec};
pub use geometry::Pose2;
pub use run_state::RunState;
pub use stamp::Stamp;
