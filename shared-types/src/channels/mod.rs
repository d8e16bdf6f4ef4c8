//! One file per channel of design.md's table: the `#[repr(C)]` payload, its service name and its
//! limits. Payloads are fixed-size (arrays plus a length), hold no pointers, and keep enums as plain
//! integers so that a reader can reject a value no variant has instead of reading undefined bytes.

pub mod command;
pub mod encoder;
pub mod motor;
pub mod odometry;
pub mod path;
pub mod pose_fix;
pub mod rt_wake;
pub mod safety;
pub mod scan;
pub mod status;
pub mod timing;
pub mod truth;

pub use command::{Command, CommandKind};
pub use encoder::EncoderCounts;
pub use motor::MotorDuties;
pub use odometry::Odometry;
pub use path::{PathPoint, TimedPath, PATH_CAPACITY};
pub use pose_fix::PoseFix;
pub use safety::Safety;
pub use scan::{ScanRecord, SCAN_CAPACITY};
pub use status::Status;
pub use timing::{CycleRecord, TimingBatch, TIMING_BATCH};
pub use truth::Truth;

/// Every channel spec, for tools that open them all (recorder, tests).
pub const ALL: [crate::ChannelSpec; 11] = [
    <Odometry as crate::Channel>::SPEC,
    <PoseFix as crate::Channel>::SPEC,
    <TimedPath as crate::Channel>::SPEC,
    <Safety as crate::Channel>::SPEC,
    <Command as crate::Channel>::SPEC,
    <Status as crate::Channel>::SPEC,
    <TimingBatch as crate::Channel>::SPEC,
    <ScanRecord as crate::Channel>::SPEC,
    <MotorDuties as crate::Channel>::SPEC,
    <EncoderCounts as crate::Channel>::SPEC,
    <Truth as crate::Channel>::SPEC,
];
