//! The simulator's true poses (`sim/truth`) of a recording, for the issue-12 diagnostics
//! (`truth_grid`, `slam_vs_truth`); included by `#[path]`, not an example of its own.

use std::path::Path;

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

#[derive(serde::Deserialize)]
struct TruthRow {
    stamp: u64,
    x: f64,
    y: f64,
    theta: f64,
}

/// Every `sim/truth` record of `mcap` as (stamp ns, pose), in stamp order.
pub fn read(mcap: &Path) -> Vec<(u64, Pose2)> {
    let mut truth = Vec::new();
    recording::McapFile::open(mcap)
        .unwrap()
        .for_each_message(|m| {
            if m.topic == "sim/truth" {
                for r in m.records::<TruthRow>()? {
                    truth.push((r.stamp, Pose2::new(r.x, r.y, r.theta)));
                }
            }
            Ok(())
        })
        .unwrap();
    truth.sort_by_key(|e| e.0);
    truth
}

/// The true pose at `t` (ns), linear between the 100 Hz samples (needs at least two).
pub fn at(truth: &[(u64, Pose2)], t: u64) -> Pose2 {
    let i = truth.partition_point(|e| e.0 < t).clamp(1, truth.len() - 1);
    let ((t0, a), (t1, b)) = (truth[i - 1], truth[i]);
    let w = if t1 > t0 { (t as f64 - t0 as f64) / (t1 as f64 - t0 as f64) } else { 0.0 };
    Pose2::new(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y), a.theta + w * wrap_angle(b.theta - a.theta))
}
