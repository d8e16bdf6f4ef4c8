//! Reading the timing traces out of a recording: rt-loop's cycle records (`robot/timing`),
//! perception's pose fixes (`robot/pose_fix`) and scan timings (`robot/scan`). Messages are read
//! in file order with the official MCAP reader. A recording that ends without its summary (the
//! recorder was killed) is read up to its last complete chunk, with a warning; a file that is not
//! MCAP, or is damaged before its end, is an error naming the file and the place.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The file cannot be read.
    #[error("{}: cannot read: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's reason.
        reason: String,
    },
    /// The file does not start with the MCAP magic.
    #[error("{}: not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file is complete (it ends with the magic) but a record inside is damaged.
    #[error("{}: corrupt MCAP after message {after_messages}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Messages read before the damage.
        after_messages: u64,
        /// The reader's reason.
        reason: String,
    },
    /// A message on a known topic does not have the fields of its schema.
    #[error("{}: message {index} on `{topic}` (log time {log_time} ns): {reason}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its position among all messages, from 0.
        index: u64,
        /// Its log time.
        log_time: u64,
        /// serde_json's reason.
        reason: String,
    },
}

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

#[derive(Deserialize)]
struct Batch {
    records: Vec<Cycle>,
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
    let bytes = std::fs::read(path).map_err(|e| TraceError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(TraceError::NotMcap { path: path.to_path_buf() });
    }
    let complete = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| TraceError::Corrupt { path: path.to_path_buf(), after_messages: 0, reason: e.to_string() })?;
    let mut trace = Trace::default();
    for message in stream {
        let message = match message {
            Ok(m) => m,
            Err(e) if complete => return Err(TraceError::Corrupt { path: path.to_path_buf(), after_messages: trace.messages, reason: e.to_string() }),
            Err(e) => {
                trace.warning = Some(format!(
                    "{}: the recording ends without its summary (interrupted?); read {} messages up to its last complete chunk, then: {e}",
                    path.display(),
                    trace.messages
                ));
                break;
            }
        };
        let index = trace.messages;
        trace.messages += 1;
        let bad = |reason: serde_json::Error| TraceError::Message {
            path: path.to_path_buf(),
            topic: message.channel.topic.clone(),
            index,
            log_time: message.log_time,
            reason: reason.to_string(),
        };
        match message.channel.topic.as_str() {
            "robot/timing" => trace.cycles.extend(serde_json::from_slice::<Batch>(&message.data).map_err(bad)?.records),
            "robot/pose_fix" => trace.fixes.push(serde_json::from_slice(&message.data).map_err(bad)?),
            "robot/scan" => trace.scans.push(serde_json::from_slice(&message.data).map_err(bad)?),
            _ => {}
        }
    }
    // By deadline, not by counter: a restarted rt-loop counts from 0 again.
    trace.cycles.sort_by_key(|c| (c.deadline, c.cycle));
    trace.cycles.dedup();
    Ok(trace)
}
