//! The one clock of the system: `CLOCK_MONOTONIC` in nanoseconds (design.md, "Time").
//!
//! Both processes run on one host, so every stamp in every message is comparable.
//! The lidar's own 24-bit ms clock is mapped onto this one by the driver.

use iceoryx2::prelude::ZeroCopySend;

/// A point in time on `CLOCK_MONOTONIC`, in nanoseconds since an arbitrary origin
/// (the kernel's boot). Zero means "never" / "not set".
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, ZeroCopySend)]
pub struct Stamp {
    /// Nanoseconds on `CLOCK_MONOTONIC`.
    pub nanos: u64,
}

impl Stamp {
    /// The "never" stamp.
    pub const ZERO: Stamp = Stamp { nanos: 0 };

    /// Reads `CLOCK_MONOTONIC`. Real-time safe (a vDSO call, no allocation, no lock).
    pub fn now() -> Stamp {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        Stamp::from_timespec(ts)
    }

    /// Converts a `timespec` read from `CLOCK_MONOTONIC`.
    pub fn from_timespec(ts: libc::timespec) -> Stamp {
        let nanos = (ts.tv_sec.max(0) as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec.max(0) as u64);
        Stamp { nanos }
    }

    /// This stamp as a `timespec` (for `clock_nanosleep` with `TIMER_ABSTIME`).
    pub fn to_timespec(self) -> libc::timespec {
        libc::timespec {
            tv_sec: (self.nanos / 1_000_000_000) as libc::time_t,
            tv_nsec: (self.nanos % 1_000_000_000) as libc::c_long,
        }
    }

    /// A stamp from nanoseconds.
    pub const fn from_nanos(nanos: u64) -> Stamp {
        Stamp { nanos }
    }

    /// A stamp from seconds (rounded to the nanosecond; negative clamps to zero).
    pub fn from_secs_f64(secs: f64) -> Stamp {
        Stamp { nanos: (secs * 1e9).round().max(0.0) as u64 }
    }

    /// Seconds since the clock's origin.
    pub fn as_secs_f64(self) -> f64 {
        self.nanos as f64 * 1e-9
    }

    /// True for the "never" stamp.
    pub fn is_zero(self) -> bool {
        self.nanos == 0
    }

    /// `self − earlier` in seconds (negative when `earlier` is later).
    pub fn secs_since(self, earlier: Stamp) -> f64 {
        (self.nanos as i128 - earlier.nanos as i128) as f64 * 1e-9
    }

    /// `self − earlier` in nanoseconds, saturating at zero.
    pub fn nanos_since(self, earlier: Stamp) -> u64 {
        self.nanos.saturating_sub(earlier.nanos)
    }

    /// This stamp moved by `nanos` (saturating).
    pub fn add_nanos(self, nanos: u64) -> Stamp {
        Stamp { nanos: self.nanos.saturating_add(nanos) }
    }

    /// This stamp moved by `secs` seconds, either way (saturating at zero).
    pub fn add_secs_f64(self, secs: f64) -> Stamp {
        let nanos = self.nanos as f64 + secs * 1e9;
        Stamp { nanos: nanos.round().max(0.0) as u64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn now_is_monotonic_and_nonzero() {
        let a = Stamp::now();
        let b = Stamp::now();
        assert!(!a.is_zero());
        assert!(b >= a);
    }

    #[test]
    fn timespec_round_trip() {
        let s = Stamp::from_nanos(12_345_678_901_234);
        assert_eq!(Stamp::from_timespec(s.to_timespec()), s);
        assert!((s.add_secs_f64(-0.5).secs_since(s) + 0.5).abs() < 1e-9);
    }
}
