//! A short history of the true pose, shared by the plant thread (writer, every step) and the lidar
//! source (reader, once per scan), so each lidar step is cast from the pose at *its* time
//! (thesis §4: the sweep takes 100 ms while the robot moves). One mutex, held for a push or for
//! copying one sweep's worth of entries.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

/// Entries kept: 1 s at the plant's 1 kHz plus slack.
pub const CAPACITY: usize = 2048;

/// The shared ring of (host time, pose of `base` in `map`).
#[derive(Debug, Clone, Default)]
pub struct PoseHistory {
    ring: Arc<Mutex<VecDeque<(Stamp, Pose2)>>>,
}

impl PoseHistory {
    /// An empty history with its capacity reserved.
    pub fn new() -> PoseHistory {
        PoseHistory { ring: Arc::new(Mutex::new(VecDeque::with_capacity(CAPACITY))) }
    }

    /// Appends the pose at `stamp` (stamps must not decrease), dropping the oldest when full.
    /// Does not allocate.
    pub fn push(&self, stamp: Stamp, pose: Pose2) {
        let mut ring = self.ring.lock().unwrap_or_else(PoisonError::into_inner);
        if ring.len() == CAPACITY {
            ring.pop_front();
        }
        ring.push_back((stamp, pose));
    }

    /// The newest stamp (zero when empty).
    pub fn latest_stamp(&self) -> Stamp {
        let ring = self.ring.lock().unwrap_or_else(PoisonError::into_inner);
        ring.back().map_or(Stamp::ZERO, |e| e.0)
    }

    /// Copies the entries covering `[from, to]` (plus one on each side) into `out`.
    pub fn copy_span(&self, from: Stamp, to: Stamp, out: &mut Vec<(Stamp, Pose2)>) {
        out.clear();
        let ring = self.ring.lock().unwrap_or_else(PoisonError::into_inner);
        let first = ring.partition_point(|e| e.0 < from).saturating_sub(1);
        let last = ring.partition_point(|e| e.0 <= to);
        out.extend(ring.range(first..(last + 1).min(ring.len())).copied());
    }
}

/// The pose at `stamp` from time-ordered `entries`: linear in between (heading the short way
/// round), the nearest end outside. `None` when `entries` is empty.
pub fn interpolate(entries: &[(Stamp, Pose2)], stamp: Stamp) -> Option<Pose2> {
    let i = entries.partition_point(|e| e.0 < stamp);
    if i == 0 {
        return entries.first().map(|e| e.1);
    }
    if i == entries.len() {
        return entries.last().map(|e| e.1);
    }
    let ((s0, p0), (s1, p1)) = (entries[i - 1], entries[i]);
    let span = s1.nanos_since(s0);
    let a = if span == 0 { 1.0 } else { stamp.nanos_since(s0) as f64 / span as f64 };
    Some(Pose2::new(
        p0.x + a * (p1.x - p0.x),
        p0.y + a * (p1.y - p0.y),
        wrap_angle(p0.theta + a * wrap_angle(p1.theta - p0.theta)),
    ))
}
