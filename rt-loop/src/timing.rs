//! Wake latency and compute time histograms (preallocated; recording allocates nothing) and the
//! `--timing-summary` JSON.

use hdrhistogram::Histogram;
use shared_types::Stamp;

/// The histograms, in nanoseconds, 1 ns … 10 s at 3 significant digits.
#[derive(Debug)]
pub struct TimingStats {
    wake: Histogram<u64>,
    /// The timer's own latency: the sleep's return − its target (the deadline − the wake spin).
    timer: Histogram<u64>,
    /// Cycles whose sleep returned after the deadline (the wake spin did not cover the timer).
    timer_past_deadline: u64,
    compute: Histogram<u64>,
    /// Pose fix publish stamp → wake of the cycle that used it.
    fix_to_applied: Histogram<u64>,
    /// Safety verdict publish stamp → wake of the cycle that used it.
    safety_to_applied: Histogram<u64>,
    /// Stop command stamp → end of the cycle that wrote neutral duties to the backend.
    stop_to_neutral: Histogram<u64>,
    /// Inputs (by [`Input`]) used later than by the first cycle that started after their publish.
    late: [u64; 3],
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
}

/// What `--timing-summary` writes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// Wake latency (wake − deadline) percentiles, µs.
    pub wake_p50_us: f64,
    /// p99.
    pub wake_p99_us: f64,
    /// p99.9.
    pub wake_p999_us: f64,
    /// Maximum.
    pub wake_max_us: f64,
    /// The timer's own latency (its return − the deadline − `wake_spin_us`) p50, µs: with the
    /// wake spin on, what the spin absorbs (issue #17).
    pub timer_wake_p50_us: f64,
    /// p99.
    pub timer_wake_p99_us: f64,
    /// Cycles whose sleep returned after their deadline: the spin did not cover the timer's
    /// latency (all cycles but early wakes when the spin is off).
    pub timer_past_deadline: u64,
    /// Compute time (read → update → write) p50, µs.
    pub compute_p50_us: f64,
    /// p99.
    pub compute_p99_us: f64,
    /// Maximum.
    pub compute_max_us: f64,
    /// Pose fixes used; publish → the wake of the cycle that used it, p50 µs.
    pub pose_fixes: u64,
    /// p50.
    pub pose_fix_to_applied_p50_us: f64,
    /// p99.
    pub pose_fix_to_applied_p99_us: f64,
    /// Maximum.
    pub pose_fix_to_applied_max_us: f64,
    /// Safety verdicts used; publish → the wake of the cycle that used it.
    pub safety_verdicts: u64,
    /// p50.
    pub safety_to_applied_p50_us: f64,
    /// p99.
    pub safety_to_applied_p99_us: f64,
    /// Maximum.
    pub safety_to_applied_max_us: f64,
    /// Stop commands seen; stamp → neutral duties written to the motor backend.
    pub stops: u64,
    /// p50.
    pub stop_to_neutral_p50_us: f64,
    /// p99.
    pub stop_to_neutral_p99_us: f64,
    /// Maximum.
    pub stop_to_neutral_max_us: f64,
    /// Pose fixes used later than by the first cycle that started after their publish stamp
    /// (issue #17's goal: zero; a stall or a late relay shows here).
    pub pose_fixes_late: u64,
    /// Safety verdicts used later than by the first cycle that started after their publish.
    pub safety_verdicts_late: u64,
    /// Stops applied later than by the first cycle that started after their stamp.
    pub stops_late: u64,
}

/// Which input latency [`TimingStats::input`] records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A pose fix, publish → wake.
    PoseFix,
    /// A safety verdict, publish → wake.
    Safety,
    /// A stop command, stamp → neutral written.
    Stop,
}

/// Histograms could not be created (a bug in the bounds).
#[derive(Debug, thiserror::Error)]
#[error("timing histogram: {0}")]
pub struct HistogramError(String);

impl TimingStats {
    /// Empty statistics (allocates the histograms; configure only).
    pub fn new() -> Result<TimingStats, HistogramError> {
        let make = || Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).map_err(|e| HistogramError(e.to_string()));
        Ok(TimingStats {
            wake: make()?,
            timer: make()?,
            timer_past_deadline: 0,
            compute: make()?,
            fix_to_applied: make()?,
            safety_to_applied: make()?,
            stop_to_neutral: make()?,
            late: [0; 3],
            cycles: 0,
            overruns: 0,
        })
    }

    /// Records one cycle. Real-time safe (counts into preallocated buckets; out-of-range values
    /// saturate).
    pub fn record(&mut self, wake_latency_ns: u64, compute_ns: u64) {
        self.wake.saturating_record(wake_latency_ns.max(1));
        self.compute.saturating_record(compute_ns.max(1));
        self.cycles += 1;
    }

    /// Records when the sleep before the cycle at `deadline` returned (`timer`), the wake spin
    /// being `spin_ns`. Real-time safe.
    pub fn record_timer(&mut self, timer: Stamp, deadline: Stamp, spin_ns: u64) {
        let target = Stamp::from_nanos(deadline.nanos.saturating_sub(spin_ns));
        self.timer.saturating_record(timer.nanos_since(target).max(1));
        self.timer_past_deadline += u64::from(timer > deadline);
    }

    /// Records one input's latency, and whether a cycle that started after its publish stamp
    /// went by without it (`late`). Real-time safe.
    pub fn input(&mut self, input: Input, latency_ns: u64, late: bool) {
        let (h, i) = match input {
            Input::PoseFix => (&mut self.fix_to_applied, 0),
            Input::Safety => (&mut self.safety_to_applied, 1),
            Input::Stop => (&mut self.stop_to_neutral, 2),
        };
        h.saturating_record(latency_ns.max(1));
        self.late[i] += u64::from(late);
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let us = |ns: u64| ns as f64 / 1000.0;
        let q = |h: &Histogram<u64>, q: f64| if h.is_empty() { 0.0 } else { us(h.value_at_quantile(q)) };
        Summary {
            cycles: self.cycles,
            overruns: self.overruns,
            wake_p50_us: us(self.wake.value_at_quantile(0.5)),
            wake_p99_us: us(self.wake.value_at_quantile(0.99)),
            wake_p999_us: us(self.wake.value_at_quantile(0.999)),
            wake_max_us: us(self.wake.max()),
            timer_wake_p50_us: q(&self.timer, 0.5),
            timer_wake_p99_us: q(&self.timer, 0.99),
            timer_past_deadline: self.timer_past_deadline,
            compute_p50_us: us(self.compute.value_at_quantile(0.5)),
            compute_p99_us: us(self.compute.value_at_quantile(0.99)),
            compute_max_us: us(self.compute.max()),
            pose_fixes: self.fix_to_applied.len(),
            pose_fix_to_applied_p50_us: q(&self.fix_to_applied, 0.5),
            pose_fix_to_applied_p99_us: q(&self.fix_to_applied, 0.99),
            pose_fix_to_applied_max_us: q(&self.fix_to_applied, 1.0),
            safety_verdicts: self.safety_to_applied.len(),
            safety_to_applied_p50_us: q(&self.safety_to_applied, 0.5),
            safety_to_applied_p99_us: q(&self.safety_to_applied, 0.99),
            safety_to_applied_max_us: q(&self.safety_to_applied, 1.0),
            stops: self.stop_to_neutral.len(),
            stop_to_neutral_p50_us: q(&self.stop_to_neutral, 0.5),
            stop_to_neutral_p99_us: q(&self.stop_to_neutral, 0.99),
            stop_to_neutral_max_us: q(&self.stop_to_neutral, 1.0),
            pose_fixes_late: self.late[0],
            safety_verdicts_late: self.late[1],
            stops_late: self.late[2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_values() {
        let mut t = TimingStats::new().unwrap();
        for i in 1..=1000u64 {
            t.record(i * 1000, 5000);
        }
        let s = t.summary();
        assert_eq!(s.cycles, 1000);
        assert!((s.wake_p50_us - 500.0).abs() < 1.0, "{s:?}");
        assert!((s.wake_p99_us - 990.0).abs() < 1.0, "{s:?}");
        assert!((s.wake_max_us - 1000.0).abs() < 1.0, "{s:?}");
        assert!((s.compute_p99_us - 5.0).abs() < 0.01, "{s:?}");
        let d = Stamp::from_nanos(1_000_000_000);
        // Spin 50 µs: a timer 20 µs after its target is 30 µs before the deadline (covered), one
        // 70 µs after it is 20 µs past the deadline.
        t.record_timer(Stamp::from_nanos(d.nanos - 30_000), d, 50_000);
        t.record_timer(Stamp::from_nanos(d.nanos + 20_000), d, 50_000);
        let s = t.summary();
        assert_eq!(s.timer_past_deadline, 1, "{s:?}");
        assert!((s.timer_wake_p50_us - 20.0).abs() < 0.1 && (s.timer_wake_p99_us - 70.0).abs() < 0.1, "{s:?}");
        assert_eq!((s.pose_fixes, s.stops, s.pose_fix_to_applied_p99_us), (0, 0, 0.0), "nothing recorded: zeros");
        t.input(Input::Stop, 300_000, false);
        t.input(Input::PoseFix, 800_000, true);
        let s = t.summary();
        assert_eq!((s.stops, s.pose_fixes, s.safety_verdicts), (1, 1, 0));
        assert_eq!((s.stops_late, s.pose_fixes_late, s.safety_verdicts_late), (0, 1, 0));
        assert!((s.stop_to_neutral_max_us - 300.0).abs() < 0.5, "{s:?}");
        assert!((s.pose_fix_to_applied_p50_us - 800.0).abs() < 1.0, "{s:?}");
    }
}
