//! sim: the swap-in for the hardware (design.md). It reads duties where the motor pins would be
//! and serves SCIP 2.0 on a pty where the lidar would be; nothing above that boundary can tell.
//!
//! - [`scenario`]: the scenario files (map, robot, obstacles, plant and lidar constants).
//! - [`world`]: walls and scheduled obstacles; rays, clearance and contact of the footprint.
//! - [`lidar`]: the URG-04LX sweep as a ray caster (steps, timing, noise, error codes).
//! - [`dataset`]: `sim dataset`, CARMEN logs at random free poses.

pub mod dataset;
pub mod emulator;
pub mod lidar;
pub mod scenario;
pub mod world;
