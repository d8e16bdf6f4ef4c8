//! Range sources behind one trait: what the emulated sensor "sees". The simulator's world raycast
//! implements it too (sim::lidar).

use shared_types::Stamp;

/// URG-04LX steps 0..=768.
pub const STEPS: usize = 769;

/// Time between two steps (s): 60 / (600 rpm · 1024 steps) ≈ 97.66 µs (scip2.md §4).
pub const STEP_PERIOD_S: f64 = 60.0 / (600.0 * 1024.0);

/// A source of scans.
pub trait RangeSource: Send {
    /// Fill `ranges_mm[step]` for every step 0..=768 of the scan whose step 0 is measured at host
    /// time `scan_start` (CLOCK_MONOTONIC); step s is measured at scan_start + s·(60/(600·1024)) s.
    /// Values: 20..=5600 mm are ranges, values < 20 are URG error codes. Return false when the
    /// source has no more scans (e.g. a replay ended).
    fn fill(&mut self, scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool;
}

/// The same scan every time.
#[derive(Debug, Clone)]
pub struct FixedSource {
    ranges_mm: [u16; STEPS],
}

impl FixedSource {
    /// Every step at `range_mm`.
    pub fn uniform(range_mm: u16) -> FixedSource {
        FixedSource { ranges_mm: [range_mm; STEPS] }
    }

    /// Steps `first_step..` from `ranges_mm`, the others 0 ("no echo" error code).
    pub fn from_ranges(first_step: usize, ranges_mm: &[u16]) -> FixedSource {
        let mut all = [0u16; STEPS];
        for (slot, &r) in all.iter_mut().skip(first_step).zip(ranges_mm) {
            *slot = r;
        }
        FixedSource { ranges_mm: all }
    }
}

impl RangeSource for FixedSource {
    fn fill(&mut self, _scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool {
        *ranges_mm = self.ranges_mm;
        true
    }
}

/// A different, reproducible scan each time: scan `k` has `ranges[step] = pattern(k, step)`, with
/// the scan index readable back from step 44 (so a test can check any received scan exactly).
/// Every 37th step carries an error code (1…19) to exercise them too.
#[derive(Debug, Clone, Default)]
pub struct PatternSource {
    next: u64,
    limit: Option<u64>,
}

impl PatternSource {
    /// An endless pattern.
    pub fn new() -> PatternSource {
        PatternSource { next: 0, limit: None }
    }

    /// A pattern of `scans` scans, then the source ends.
    pub fn finite(scans: u64) -> PatternSource {
        PatternSource { next: 0, limit: Some(scans) }
    }

    /// The range of `step` in scan `k`.
    pub fn range(k: u64, step: usize) -> u16 {
        if step == 44 {
            return 20 + (k % 5000) as u16;
        }
        if step.is_multiple_of(37) {
            return 1 + ((k as usize + step) % 19) as u16;
        }
        20 + ((k as usize * 7 + step * 13) % 5581) as u16
    }

    /// The scan index encoded in a scan's step-44 range (modulo 5000).
    pub fn index_of(range_at_step_44: u16) -> u64 {
        u64::from(range_at_step_44.saturating_sub(20))
    }
}

impl RangeSource for PatternSource {
    fn fill(&mut self, _scan_start: Stamp, ranges_mm: &mut [u16; STEPS]) -> bool {
        if self.limit.is_some_and(|l| self.next >= l) {
            return false;
        }
        let k = self.next;
        for (step, r) in ranges_mm.iter_mut().enumerate() {
            *r = PatternSource::range(k, step);
        }
        self.next += 1;
        true
    }
}
