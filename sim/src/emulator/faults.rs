//! Line faults on the way out: corrupt one byte of a line, or drop the line (issue 3).

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::config::FaultConfig;

/// What was injected into one batch of bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    /// Lines with one byte corrupted.
    pub corrupted: u64,
    /// Lines dropped.
    pub dropped: u64,
}

/// Applies the line faults of a [`FaultConfig`] with its own seeded generator.
#[derive(Debug, Clone)]
pub struct LineFaults {
    rng: StdRng,
    corrupt_fraction: f64,
    drop_fraction: f64,
}

impl LineFaults {
    /// From the config (seeded: same seed, same faults).
    pub fn new(config: &FaultConfig) -> LineFaults {
        LineFaults { rng: StdRng::seed_from_u64(config.seed), corrupt_fraction: config.corrupt_line_fraction, drop_fraction: config.drop_line_fraction }
    }

    /// True when no fault can happen.
    pub fn is_off(&self) -> bool {
        self.corrupt_fraction <= 0.0 && self.drop_fraction <= 0.0
    }

    /// Copies `bytes` to `out` line by line, dropping or corrupting lines. A corrupted line has
    /// the low bit of one of its characters flipped (never the LF), which always changes the
    /// 6-bit sum, so the receiver can tell.
    pub fn apply(&mut self, bytes: &[u8], out: &mut Vec<u8>) -> Injected {
        let mut injected = Injected::default();
        if self.is_off() {
            out.extend_from_slice(bytes);
            return injected;
        }
        for line in bytes.split_inclusive(|&b| b == b'\n') {
            if self.drop_fraction > 0.0 && self.rng.random::<f64>() < self.drop_fraction {
                injected.dropped += 1;
                continue;
            }
            let start = out.len();
            out.extend_from_slice(line);
            let content = line.len() - usize::from(line.last() == Some(&b'\n'));
            if content > 0 && self.corrupt_fraction > 0.0 && self.rng.random::<f64>() < self.corrupt_fraction {
                let i = self.rng.random_range(0..content);
                out[start + i] ^= 1;
                injected.corrupted += 1;
            }
        }
        injected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_or_nothing_fractions() {
        let bytes = b"MD0044072501000\n99b\n\n";
        let mut all = LineFaults::new(&FaultConfig { corrupt_line_fraction: 1.0, ..FaultConfig::default() });
        let mut out = Vec::new();
        assert_eq!(all.apply(bytes, &mut out), Injected { corrupted: 2, dropped: 0 });
        assert_eq!(out.len(), bytes.len());
        assert_ne!(&out[..], &bytes[..]);
        assert_eq!(out.iter().filter(|&&b| b == b'\n').count(), 3);
        let mut drop = LineFaults::new(&FaultConfig { drop_line_fraction: 1.0, ..FaultConfig::default() });
        out.clear();
        assert_eq!(drop.apply(bytes, &mut out), Injected { corrupted: 0, dropped: 3 });
        assert!(out.is_empty());
    }
}
