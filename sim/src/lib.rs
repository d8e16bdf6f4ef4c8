//! sim: the swap-in for the hardware (design.md). Motor plant, world, lidar raycast, SCIP 2.0 emulator.

pub mod emulator;
