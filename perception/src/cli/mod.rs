//! Subcommands of the `perception` binary.
pub mod bench_global;
pub mod bench_localize;
pub mod bench_plan;
pub mod bench_slam;
pub mod lidar_dump;
pub mod replay;
pub mod run;
