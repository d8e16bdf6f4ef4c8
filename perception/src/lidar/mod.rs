//! The Hokuyo URG-04LX driver over a serial device (issue 3; scip2.md). The protocol is the shared
//! `scip2` codec; this module adds the device I/O ([`session`]), the connect sequence
//! ([`connect`]), the sensor clock mapping ([`clock`]) and the recovering stream ([`driver`]).

pub mod clock;
pub mod connect;
pub mod counters;
pub mod driver;
pub mod error;
pub mod scan;
pub mod session;

pub use clock::SensorClock;
pub use connect::SensorInfo;
pub use counters::LidarCounters;
pub use driver::{LidarDriver, LidarState};
pub use error::LidarError;
pub use scan::{LidarScan, MAX_BEAMS};
