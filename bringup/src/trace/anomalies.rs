//! Anomaly flags of the trace report: missed deadlines, stale pose fixes, bursts of late
//! wake-ups. Field names are part of the JSON output and stay stable; times are given both as
//! seconds since the trace's first deadline (`t_s`) and as CLOCK_MONOTONIC stamps (`*_ns`).

use serde::Serialize;

use super::load::Cycle;

/// What counts as an anomaly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Thresholds {
    /// A cycle's newest pose fix is stale when `wake − fix scan stamp` exceeds this.
    pub stale_fix_ns: u64,
    /// A wake-up is late when `wake − deadline` exceeds this.
    pub late_wake_ns: u64,
    /// This many consecutive late wake-ups (or more) make a burst.
    pub burst_min_cycles: usize,
}

impl Default for Thresholds {
    /// 1.5 s: past the thesis's worst perception dead time (1.1 s) with margin; 200 µs: a fifth of
    /// the 1 ms period; 5 cycles: longer than a single scheduler hiccup.
    fn default() -> Thresholds {
        Thresholds { stale_fix_ns: 1_500_000_000, late_wake_ns: 200_000, burst_min_cycles: 5 }
    }
}

/// A cycle that missed its deadline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Miss {
    /// Its cycle counter.
    pub cycle: u64,
    /// Its deadline, seconds since the start.
    pub t_s: f64,
    /// Its deadline.
    pub deadline_ns: u64,
    /// When it woke.
    pub wake_ns: u64,
    /// When it finished.
    pub compute_end_ns: u64,
    /// `compute_end − next deadline`.
    pub late_by_ns: u64,
    /// Grid deadlines it cost (as rt-loop's `overruns` counts them).
    pub deadlines_skipped: u64,
    /// It woke only after its next deadline (else it woke in time and computed too long).
    pub woke_after_next_deadline: bool,
}

/// A run of consecutive cycles with a condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// First cycle counter of the run.
    pub first_cycle: u64,
    /// Last cycle counter of the run.
    pub last_cycle: u64,
    /// Cycles in the run.
    pub cycles: usize,
    /// The first cycle's wake, seconds since the start.
    pub start_t_s: f64,
    /// The last cycle's wake, seconds since the start.
    pub end_t_s: f64,
    /// The first cycle's wake.
    pub start_ns: u64,
    /// The largest value in the run (wake latency or fix age).
    pub max_ns: u64,
}

/// Every flag raised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Anomalies {
    /// The thresholds used.
    pub thresholds: Thresholds,
    /// Number of `missed_deadlines`.
    pub missed_deadline_count: usize,
    /// Cycles that missed their deadline.
    pub missed_deadlines: Vec<Miss>,
    /// Number of `stale_fixes` episodes.
    pub stale_fix_count: usize,
    /// Runs of cycles whose newest pose fix was older than the threshold.
    pub stale_fixes: Vec<Episode>,
    /// Number of `late_wake_bursts`.
    pub late_wake_burst_count: usize,
    /// Runs of at least `burst_min_cycles` consecutive late wake-ups.
    pub late_wake_bursts: Vec<Episode>,
}

/// Runs of consecutive cycles (counter + 1) where `value` is `Some` and above `threshold`.
fn episodes(cycles: &[Cycle], start: u64, min_len: usize, threshold: u64, value: impl Fn(&Cycle) -> Option<u64>) -> Vec<Episode> {
    let t = |stamp: u64| (i128::from(stamp) - i128::from(start)) as f64 * 1e-9;
    let mut out = Vec::new();
    let mut run: Option<(usize, usize, u64)> = None; // first index, last index, max
    let close = |run: Option<(usize, usize, u64)>, out: &mut Vec<Episode>| {
        if let Some((first, last, max)) = run {
            if last - first + 1 >= min_len {
                let (a, b) = (&cycles[first], &cycles[last]);
                out.push(Episode { first_cycle: a.cycle, last_cycle: b.cycle, cycles: last - first + 1, start_t_s: t(a.wake), end_t_s: t(b.wake), start_ns: a.wake, max_ns: max });
            }
        }
    };
    for (i, c) in cycles.iter().enumerate() {
        let above = value(c).filter(|&v| v > threshold);
        let follows = i > 0 && c.cycle == cycles[i - 1].cycle + 1;
        run = match (run, above) {
            (Some((first, last, max)), Some(v)) if follows && last == i - 1 => Some((first, i, max.max(v))),
            (previous, Some(v)) => {
                close(previous, &mut out);
                Some((i, i, v))
            }
            (previous, None) => {
                close(previous, &mut out);
                None
            }
        };
    }
    close(run, &mut out);
    out
}

/// Flags the anomalies of `cycles` (deadline order); misses need the period.
pub fn find(cycles: &[Cycle], period_ns: Option<u64>, thresholds: &Thresholds) -> Anomalies {
    let start = cycles.first().map(|c| c.deadline).unwrap_or(0);
    let mut missed = Vec::new();
    if let Some(period) = period_ns.filter(|&p| p > 0) {
        for c in cycles {
            let next = c.deadline.saturating_add(period);
            if c.compute_end >= next {
                let late_by = c.compute_end - next;
                missed.push(Miss {
                    cycle: c.cycle,
                    t_s: (i128::from(c.deadline) - i128::from(start)) as f64 * 1e-9,
                    deadline_ns: c.deadline,
                    wake_ns: c.wake,
                    compute_end_ns: c.compute_end,
                    late_by_ns: late_by,
                    deadlines_skipped: late_by / period + 1,
                    woke_after_next_deadline: c.wake >= next,
                });
            }
        }
    }
    let stale = episodes(cycles, start, 1, thresholds.stale_fix_ns, |c| {
        (c.pose_fix_scan_stamp != 0).then(|| c.wake.saturating_sub(c.pose_fix_scan_stamp))
    });
    let bursts = episodes(cycles, start, thresholds.burst_min_cycles.max(1), thresholds.late_wake_ns, |c| Some(c.wake.saturating_sub(c.deadline)));
    Anomalies {
        thresholds: *thresholds,
        missed_deadline_count: missed.len(),
        missed_deadlines: missed,
        stale_fix_count: stale.len(),
        stale_fixes: stale,
        late_wake_burst_count: bursts.len(),
        late_wake_bursts: bursts,
    }
}
