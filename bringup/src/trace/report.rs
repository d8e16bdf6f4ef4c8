//! The figures of `robot trace report`. Every field name of [`Report`] is part of the JSON output
//! and stays stable; all durations are integer nanoseconds (`*_ns`), all `t_s` are seconds since
//! the first cycle's deadline (`start_ns`).
//!
//! Definitions:
//! - wake latency = `wake − deadline`; compute time = `compute_end − wake` (per cycle).
//! - period = the most common step between the deadlines of consecutive cycles.
//! - a **missed deadline** is a cycle whose compute ended at or after its *next* deadline
//!   (`compute_end ≥ deadline + period`) — a cycle that woke after the next deadline is one of
//!   these, since `compute_end ≥ wake`. `deadlines_skipped` counts the grid deadlines lost, as
//!   rt-loop's own `overruns` counter does; `woke_after_next_deadline` tells the two causes apart.
//! - scan → fix = `publish − scan_received` per pose fix; fix → applied = `wake − fix publish`
//!   of the cycle that applied it (`applied_pose_fix_seq ≠ 0`); age at use = `wake − fix scan
//!   stamp` of that cycle; fix age = the same on every cycle that knows a fix.
//! - percentiles are nearest-rank: the value at rank ⌈q·N⌉ of the N sorted values.

use serde::Serialize;

use shared_types::channels::timing::flags::{LONG_STEP, STEP_BOUNDED};

use super::anomalies::{self, Anomalies, Thresholds};
use super::load::{Cycle, Trace};

/// Nearest-rank percentiles of a set of durations (ns); all `None` when `count` is 0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Values.
    pub count: usize,
    /// Median.
    pub p50_ns: Option<i64>,
    /// 99th percentile.
    pub p99_ns: Option<i64>,
    /// 99.9th percentile.
    pub p999_ns: Option<i64>,
    /// Largest value.
    pub max_ns: Option<i64>,
    /// Smallest value.
    pub min_ns: Option<i64>,
    /// Arithmetic mean, rounded down.
    pub mean_ns: Option<i64>,
}

impl Summary {
    /// The summary of `values` (any order).
    pub fn of(values: &[i64]) -> Summary {
        let mut sorted = values.to_vec();
        sorted.sort_unstable();
        let n = sorted.len();
        let at = |q: f64| shared_types::stats::percentile_of_sorted(&sorted, q);
        let sum: i128 = sorted.iter().map(|&v| i128::from(v)).sum();
        Summary {
            count: n,
            p50_ns: at(0.5),
            p99_ns: at(0.99),
            p999_ns: at(0.999),
            max_ns: sorted.last().copied(),
            min_ns: sorted.first().copied(),
            mean_ns: (n > 0).then(|| sum.div_euclid(n as i128) as i64),
        }
    }
}

/// Perception's per-scan figures (from `robot/scan`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerceptionTiming {
    /// Scan records.
    pub scans: usize,
    /// Decode time.
    pub decode_ns: Summary,
    /// Filter time.
    pub filter_ns: Summary,
    /// ICP time.
    pub icp_ns: Summary,
    /// Replanning time.
    pub plan_ns: Summary,
    /// `publish − scan_stamp`: a scan's first step to its record.
    pub scan_to_publish_ns: Summary,
}

/// Everything `robot trace report` says about one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The recording.
    pub file: String,
    /// Set when the recording was cut short.
    pub warning: Option<String>,
    /// Messages read, all topics.
    pub messages: u64,
    /// Cycle records.
    pub cycles: usize,
    /// Cycles missing between records (counter gaps: batches the recorder did not get).
    pub cycles_lost: u64,
    /// The cycle period, ns (`None` without two consecutive cycles).
    pub period_ns: Option<u64>,
    /// The first cycle's deadline: t = 0 of every `t_s`.
    pub start_ns: Option<u64>,
    /// First deadline to last compute end, seconds.
    pub duration_s: f64,
    /// `wake − deadline`.
    pub wake_latency_ns: Summary,
    /// `compute_end − wake`.
    pub compute_ns: Summary,
    /// Cycles that missed their deadline (see the module doc).
    pub deadline_misses: usize,
    /// Grid deadlines lost to those misses (rt-loop's `overruns`).
    pub deadlines_skipped: u64,
    /// Cycles that advanced the model by the measured gap after skipped deadlines
    /// (`CycleRecord` flag `LONG_STEP`; 0 in recordings made before the flags were recorded).
    pub long_steps: usize,
    /// Of those, cycles whose gap exceeded rt-loop's bound and were cut to it (`STEP_BOUNDED`).
    pub bounded_steps: usize,
    /// The longest step a cycle advanced by, ns (`None` when no record has `step_ns`).
    pub max_step_ns: Option<u64>,
    /// Pose fixes recorded.
    pub pose_fixes: usize,
    /// `publish − scan_received` per pose fix.
    pub scan_to_fix_ns: Summary,
    /// Cycles that applied a pose fix.
    pub fixes_applied: usize,
    /// `wake − fix publish` of each applying cycle.
    pub fix_to_applied_ns: Summary,
    /// `wake − fix scan stamp` of each applying cycle (the dead time the fix is used with).
    pub fix_age_at_use_ns: Summary,
    /// `wake − fix scan stamp` on every cycle that knows a fix.
    pub fix_age_ns: Summary,
    /// Perception's stage timings.
    pub perception: PerceptionTiming,
    /// Flagged events.
    pub anomalies: Anomalies,
}

fn diff(later: u64, earlier: u64) -> i64 {
    (i128::from(later) - i128::from(earlier)) as i64
}

/// The most common deadline step between cycles with consecutive counters.
pub fn period_ns(cycles: &[Cycle]) -> Option<u64> {
    let mut steps: Vec<u64> = cycles
        .windows(2)
        .filter(|w| w[1].cycle == w[0].cycle + 1 && w[1].deadline > w[0].deadline)
        .map(|w| w[1].deadline - w[0].deadline)
        .collect();
    steps.sort_unstable();
    let mut best: Option<(u64, usize)> = None;
    for run in steps.chunk_by(|a, b| a == b) {
        if best.is_none_or(|(_, n)| run.len() > n) {
            best = Some((run[0], run.len()));
        }
    }
    best.map(|(step, _)| step)
}

/// Computes the report of `trace` (read from `file`).
pub fn report(file: &str, trace: &Trace, thresholds: &Thresholds) -> Report {
    let cycles = &trace.cycles;
    let period = period_ns(cycles);
    let start = cycles.first().map(|c| c.deadline);
    let wake: Vec<i64> = cycles.iter().map(|c| diff(c.wake, c.deadline)).collect();
    let compute: Vec<i64> = cycles.iter().map(|c| diff(c.compute_end, c.wake)).collect();
    let applied: Vec<&Cycle> = cycles.iter().filter(|c| c.applied_pose_fix_seq != 0).collect();
    let known = cycles.iter().filter(|c| c.pose_fix_scan_stamp != 0);
    let lost = cycles.windows(2).filter(|w| w[1].cycle > w[0].cycle).map(|w| w[1].cycle - w[0].cycle - 1).sum();
    let anomalies = anomalies::find(cycles, period, thresholds);
    let scans = &trace.scans;
    let stage = |f: fn(&super::load::ScanTiming) -> u64| Summary::of(&scans.iter().map(|s| f(s) as i64).collect::<Vec<_>>());
    Report {
        file: file.to_string(),
        warning: trace.warning.clone(),
        messages: trace.messages,
        cycles: cycles.len(),
        cycles_lost: lost,
        period_ns: period,
        start_ns: start,
        duration_s: match (cycles.first(), cycles.last()) {
            (Some(a), Some(b)) => diff(b.compute_end, a.deadline) as f64 * 1e-9,
            _ => 0.0,
        },
        wake_latency_ns: Summary::of(&wake),
        compute_ns: Summary::of(&compute),
        deadline_misses: anomalies.missed_deadlines.len(),
        deadlines_skipped: anomalies.missed_deadlines.iter().map(|m| m.deadlines_skipped).sum(),
        long_steps: cycles.iter().filter(|c| c.flags & LONG_STEP != 0).count(),
        bounded_steps: cycles.iter().filter(|c| c.flags & STEP_BOUNDED != 0).count(),
        max_step_ns: cycles.iter().map(|c| c.step_ns).filter(|&s| s > 0).max(),
        pose_fixes: trace.fixes.len(),
        scan_to_fix_ns: Summary::of(&trace.fixes.iter().map(|f| diff(f.publish_stamp, f.scan_received_stamp)).collect::<Vec<_>>()),
        fixes_applied: applied.len(),
        fix_to_applied_ns: Summary::of(&applied.iter().map(|c| diff(c.wake, c.pose_fix_publish_stamp)).collect::<Vec<_>>()),
        fix_age_at_use_ns: Summary::of(&applied.iter().map(|c| diff(c.wake, c.pose_fix_scan_stamp)).collect::<Vec<_>>()),
        fix_age_ns: Summary::of(&known.map(|c| diff(c.wake, c.pose_fix_scan_stamp)).collect::<Vec<_>>()),
        perception: PerceptionTiming {
            scans: scans.len(),
            decode_ns: stage(|s| s.decode_ns),
            filter_ns: stage(|s| s.filter_ns),
            icp_ns: stage(|s| s.icp_ns),
            plan_ns: stage(|s| s.plan_ns),
            scan_to_publish_ns: Summary::of(&scans.iter().map(|s| diff(s.publish_stamp, s.scan_stamp)).collect::<Vec<_>>()),
        },
        anomalies,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let values: Vec<i64> = (1..=1000).collect();
        let s = Summary::of(&values);
        assert_eq!((s.p50_ns, s.p99_ns, s.p999_ns, s.max_ns, s.min_ns), (Some(500), Some(990), Some(999), Some(1000), Some(1)));
        assert_eq!(s.mean_ns, Some(500));
        let one = Summary::of(&[7]);
        assert_eq!((one.p50_ns, one.p999_ns), (Some(7), Some(7)));
        assert_eq!(Summary::of(&[]).p50_ns, None);
    }
}
