//! Reading the timing traces out of a recording: rt-loop's cycle records (`robot/timing`),
//! perception's pose fixes (`robot/pose_fix`) and scan timings (`robot/scan`), through the
//! workspace's one recording reader (`recording`, shared with `perception replay`): file order, a
//! warning for a recording cut short, an error naming file and place for anything damaged.

use std::path::Path;

use serde::Deserialize;

/// Why a recording cannot be read (the shared reader's error: file, place and reason).
pub type TraceError = recording::RecordingError;

/// One rt-loop cycle (`CycleRecord`), stamps in CLOCK_MONOTONIC ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub struct Cycle {
    /// The absolute deadline the cycle slept until.
    pub deadline: u64,
    /// When it woke.
    pub wake: u64,
    /// When read → update → write finished.
    pub compute_end: u64,
    /// Scan stamp of the newest pose fix known (0: none).
    pub pose_fix_scan_stamp: u64,
    /// Publish stamp of that fix.
    pub pose_fix_publish_stamp: u64,
    /// Scan stamp of the newest safety heartbeat.
    pub safety_scan_stamp: u64,
    /// Cycle counter.
    pub cycle: u64,
    /// Sequence of the pose fix applied in this cycle (0: none).
    pub applied_pose_fix_seq: u64,
    /// Time the cycle advanced the model by, ns (0 in recordings made before it was recorded).
    #[serde(default)]
    pub step_ns: u64,
    /// `CycleRecord` flags (`LONG_STEP`, `STEP_BOUNDED`; 0 in older recordings).
    #[serde(default)]
    pub flags: u32,
}

/// The stamps of one pose fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub struct Fix {
    /// Increments per fix.
    pub seq: u64,
    /// The scan's first measured step.
    pub scan_stamp: u64,
    /// The scan's last byte read.
    pub scan_received_stamp: u64,
    /// The fix published.
    pub publish_stamp: u64,
}

/// Perception's per-scan stamps and stage durations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub struct ScanTiming {
    /// The scan's first measured step.
    pub scan_stamp: u64,
    /// The record published.
    pub publish_stamp: u64,
    /// Decode, ns.
    pub decode_ns: u64,
    /// Filters, ns.
    pub filter_ns: u64,
    /// ICP, ns.
    pub icp_ns: u64,
    /// Replanning, ns.
    pub plan_ns: u64,
}

/// The timing traces of one recording.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Cycle records in deadline order, duplicates dropped.
    pub cycles: Vec<Cycle>,
    /// Pose fixes in file order.
    pub fixes: Vec<Fix>,
    /// Scan timings in file order.
    pub scans: Vec<ScanTiming>,
    /// Messages read, all topics.
    pub messages: u64,
    /// Set when the recording was cut short (read up to its last complete chunk).
    pub warning: Option<String>,
}

/// Reads the traces of the recording at `path`.
pub fn load(path: &Path) -> Result<Trace, TraceError> {
    let file = recording::McapFile::open(path)?;
    let mut trace = Trace::default();
    let read = file.for_each_message(|m| {
        match m.topic {
            // Column batches now, `{"records": [...]}` JSON in older recordings: records() reads both.
            "robot/timing" => trace.cycles.extend(m.records::<Cycle>()?),
            "robot/pose_fix" => trace.fixes.push(m.decode()?),
            "robot/scan" => trace.scans.push(m.decode()?),
            _ => {}
        }
        Ok(())
    })?;
    trace.messages = read.messages;
    trace.warning = read.warning;
    // By deadline, not by counter: a restarted rt-loop counts from 0 again.
    trace.cycles.sort_by_key(|c| (c.deadline, c.cycle));
    trace.cycles.dedup();
    Ok(trace)
}
