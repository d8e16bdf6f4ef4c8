//! Wake latency and compute time histograms (preallocated; recording allocates nothing) and the
//! `--timing-summary` JSON.

use hdrhistogram::Histogram;

/// Both histograms, in nanoseconds, 1 ns … 10 s at 3 significant digits.
#[derive(Debug)]
pub struct TimingStats {
    wake: Histogram<u64>,
    compute: Histogram<u64>,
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
    /// Compute time (read → update → write) p50, µs.
    pub compute_p50_us: f64,
    /// p99.
    pub compute_p99_us: f64,
    /// Maximum.
    pub compute_max_us: f64,
}

/// Histograms could not be created (a bug in the bounds).
#[derive(Debug, thiserror::Error)]
#[error("timing histogram: {0}")]
pub struct HistogramError(String);

impl TimingStats {
    /// Empty statistics (allocates the histograms; configure only).
    pub fn new() -> Result<TimingStats, HistogramError> {
        let make = || Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).map_err(|e| HistogramError(e.to_string()));
        Ok(TimingStats { wake: make()?, compute: make()?, cycles: 0, overruns: 0 })
    }

    /// Records one cycle. Real-time safe (counts into preallocated buckets; out-of-range values
    /// saturate).
    pub fn record(&mut self, wake_latency_ns: u64, compute_ns: u64) {
        self.wake.saturating_record(wake_latency_ns.max(1));
        self.compute.saturating_record(compute_ns.max(1));
        self.cycles += 1;
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let us = |ns: u64| ns as f64 / 1000.0;
        Summary {
            cycles: self.cycles,
            overruns: self.overruns,
            wake_p50_us: us(self.wake.value_at_quantile(0.5)),
            wake_p99_us: us(self.wake.value_at_quantile(0.99)),
            wake_p999_us: us(self.wake.value_at_quantile(0.999)),
            wake_max_us: us(self.wake.max()),
            compute_p50_us: us(self.compute.value_at_quantile(0.5)),
            compute_p99_us: us(self.compute.value_at_quantile(0.99)),
            compute_max_us: us(self.compute.max()),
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
    }
}
