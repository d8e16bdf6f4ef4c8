//! sim: the swap-in for the hardware (design.md). It reads duties where the motor pins would be
//! and serves SCIP 2.0 on a pty where the lidar would be; nothing above that boundary can tell.
//!
//! - [`scenario`]: the scenario files (map, robot, obstacles, plant and lidar constants).
//! - [`world`]: walls and scheduled obstacles; rays, clearance and contact of the footprint.
//! - [`lidar`]: the URG-04LX sweep as a ray caster (steps, timing, noise, error codes).
//! - [`plant`], [`efficiency`]: duty → wheel → floor motion (thesis §2–§3, Table 6-1).
//! - [`simulation`], [`history`], [`truth`]: the lockstep run, pose history, ground truth.
//! - [`source`], [`run`]: the raycast behind the emulator; the real-time process.
//! - [`dataset`]: `sim dataset`, CARMEN logs at random free poses.
//! - [`drive`]: `sim drive`, the thesis's encoder experiment.
//! - [`bench`]: `sim bench`, the hot paths timed.
//! - [`emulator`]: the SCIP 2.0 emulator on a pty (issue 3).
//! - [`faults`]: `[[faults]]` on the robot itself: the kidnap (issue 13).

pub mod bench;
pub mod dataset;
pub mod drive;
pub mod efficiency;
pub mod emulator;
pub mod faults;
pub mod history;
pub mod lidar;
pub mod plant;
pub mod run;
pub mod scenario;
pub mod simulation;
pub mod source;
pub mod truth;
pub mod world;
