//! The sensor's 24-bit ms clock mapped onto host `CLOCK_MONOTONIC` (design.md "Time";
//! scip2.md §2, §4).
//!
//! - Unwrap: a timestamp more than half the range below the last one is a wrap (hokuyo_node and
//!   hokuyolx count wraps the same way).
//! - Offset: calibrated at connect with `TM1` round trips; the round trip with the smallest delay
//!   bounds the offset best (NTP's rule; urg_library's `urg_set_time` does the same).
//! - Drift: from the stream, the lower envelope of (receive time − sensor time) is the offset plus
//!   a constant transfer latency; its minimum per window of scans, fitted by a line, follows the
//!   drift of the sensor's crystal (the "convex hull"/minimum-delay idea of clock-skew estimation,
//!   Moon, Skelly & Towsley 1999). The latency at the first window is taken as the constant.

use std::collections::VecDeque;

use shared_types::Stamp;

/// Scans per envelope window (2 s at 10 Hz).
const WINDOW_SCANS: u32 = 20;
/// Windows kept for the drift fit (60 s at 10 Hz).
const MAX_WINDOWS: usize = 30;
/// 2^24 ms.
const MODULUS: u64 = 1 << 24;

/// One TM1 round trip: host send time, sensor time in the reply, host receive time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeSample {
    /// Host time the `TM1` was written.
    pub sent: Stamp,
    /// Sensor ms in the reply.
    pub sensor_ms: u32,
    /// Host time the reply was complete.
    pub received: Stamp,
}

/// Sensor ms → host time.
#[derive(Debug, Clone)]
pub struct SensorClock {
    /// host_ns − sensor_ms·1e6 at calibration.
    offset_ns: i64,
    last_raw: Option<u32>,
    wraps: u64,
    /// Envelope of the current window: (sensor ms, receive − sensor·1e6 ns).
    window_min: Option<(u64, i64)>,
    window_count: u32,
    windows: VecDeque<(u64, i64)>,
    /// Receive-minus-sensor latency of the first window (constant transfer latency).
    latency_ns: Option<i64>,
}

impl SensorClock {
    /// From TM1 round trips (at least one). Uses the sample with the smallest round trip.
    pub fn calibrate(samples: &[TimeSample]) -> Option<SensorClock> {
        let best = samples.iter().min_by_key(|s| s.received.nanos_since(s.sent))?;
        let mid = best.sent.nanos + best.received.nanos_since(best.sent) / 2;
        Some(SensorClock::with_offset(mid as i64 - i64::from(best.sensor_ms) * 1_000_000, best.sensor_ms))
    }

    /// With a known offset (host_ns − sensor_ms·1e6) and the sensor time it was taken at.
    pub fn with_offset(offset_ns: i64, sensor_ms: u32) -> SensorClock {
        SensorClock {
            offset_ns,
            last_raw: Some(sensor_ms & (MODULUS as u32 - 1)),
            wraps: 0,
            window_min: None,
            window_count: 0,
            windows: VecDeque::with_capacity(MAX_WINDOWS),
            latency_ns: None,
        }
    }

    /// Wraps seen so far.
    pub fn wraps(&self) -> u64 {
        self.wraps
    }

    /// The 24-bit timestamp unwrapped onto a 64-bit ms count.
    pub fn unwrap(&mut self, raw: u32) -> u64 {
        let raw = raw & (MODULUS as u32 - 1);
        if let Some(last) = self.last_raw {
            if u64::from(raw) + MODULUS / 2 < u64::from(last) {
                self.wraps += 1;
            }
        }
        self.last_raw = Some(raw);
        self.wraps * MODULUS + u64::from(raw)
    }

    /// Drift estimate (ppm; positive when the sensor clock runs slow against the host).
    pub fn drift_ppm(&self) -> f64 {
        // ns of host time per ms of sensor time is ppm (1 ms = 1e6 ns).
        self.fit().map_or(0.0, |(_, slope)| slope)
    }

    /// Least-squares line through the window minima: (intercept at the first point, ns per ms).
    fn fit(&self) -> Option<(f64, f64)> {
        let (x0, _) = *self.windows.front()?;
        let n = self.windows.len() as f64;
        if self.windows.len() < 2 {
            return self.windows.front().map(|&(_, y)| (y as f64, 0.0));
        }
        let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        for &(x, y) in &self.windows {
            let x = (x - x0) as f64;
            let y = y as f64;
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
        let den = n * sxx - sx * sx;
        if den.abs() < f64::EPSILON {
            return Some((sy / n, 0.0));
        }
        let slope = (n * sxy - sx * sy) / den;
        Some(((sy - slope * sx) / n, slope))
    }

    /// Host time of the unwrapped sensor time `ms`.
    pub fn host_time(&self, ms: u64) -> Stamp {
        let base = ms as f64 * 1e6;
        let offset = match (self.fit(), self.latency_ns, self.windows.front()) {
            (Some((intercept, slope)), Some(latency), Some(&(x0, _))) => intercept + slope * (ms as f64 - x0 as f64) - latency as f64,
            _ => self.offset_ns as f64,
        };
        Stamp::from_nanos((base + offset).round().max(0.0) as u64)
    }

    /// Feeds one scan: its raw timestamp and the host time its reply was complete. Returns the
    /// unwrapped ms and the host time of step 0.
    pub fn observe(&mut self, raw_ms: u32, received: Stamp) -> (u64, Stamp) {
        let ms = self.unwrap(raw_ms);
        let y = received.nanos as i64 - (ms as i64).saturating_mul(1_000_000);
        self.window_min = match self.window_min {
            Some((_, best)) if best <= y => self.window_min,
            _ => Some((ms, y)),
        };
        self.window_count += 1;
        if self.window_count >= WINDOW_SCANS {
            if let Some(point) = self.window_min.take() {
                if self.latency_ns.is_none() {
                    // The first window's minimum, measured against the TM offset, is the latency.
                    self.latency_ns = Some(point.1 - self.offset_ns);
                }
                if self.windows.len() == MAX_WINDOWS {
                    self.windows.pop_front();
                }
                self.windows.push_back(point);
            }
            self.window_count = 0;
        }
        (ms, self.host_time(ms))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwraps_the_24_bit_counter() {
        let mut c = SensorClock::with_offset(0, 16_777_000);
        assert_eq!(c.unwrap(16_777_100), 16_777_100);
        assert_eq!(c.unwrap(84), MODULUS + 84);
        assert_eq!(c.unwrap(184), MODULUS + 184);
        assert_eq!(c.wraps(), 1);
    }

    #[test]
    fn calibration_uses_the_shortest_round_trip() {
        let s = |sent: u64, ms: u32, recv: u64| TimeSample { sent: Stamp::from_nanos(sent), sensor_ms: ms, received: Stamp::from_nanos(recv) };
        // Truth: host = ms·1e6 + 5e9. Sample 2 has a 0.2 ms round trip, the others 20 ms.
        let c = SensorClock::calibrate(&[s(5_100_000_000, 110, 5_120_000_000), s(5_200_000_000, 200, 5_200_200_000), s(5_300_000_000, 315, 5_320_000_000)]).unwrap();
        let err = c.host_time(1000).nanos as i64 - (1_000_000_000 + 5_000_000_000);
        assert!(err.abs() <= 100_000, "{err} ns");
    }

    #[test]
    fn tracks_drift_and_wrap_from_the_stream() {
        // Sensor runs 200 ppm slow, starts 10 s before its wrap; replies arrive 30–33 ms after
        // step 0 (scan + transfer, jittered). The mapping must stay within 1 ms after a minute.
        let offset = 7_000_000_000i64;
        let truth = |sensor_true_ms: f64| (sensor_true_ms * 1e6 * (1.0 + 200e-6)) as i64 + offset;
        let start_ms = 16_767_216u64;
        // The TM calibration at connect measured the offset at the start (exactly, here).
        let mut c = SensorClock::with_offset(truth(start_ms as f64) - start_ms as i64 * 1_000_000, start_ms as u32);
        let mut worst_late = 0i64;
        let mut seed = 1u64;
        for k in 0..1200u64 {
            let ms = start_ms + k * 100;
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let jitter = ((seed >> 33) % 3_000_000) as i64;
            let host_step0 = truth(ms as f64);
            let received = Stamp::from_nanos((host_step0 + 30_000_000 + jitter) as u64);
            let (unwrapped, stamp) = c.observe((ms % MODULUS) as u32, received);
            assert_eq!(unwrapped, ms);
            if k > 600 {
                worst_late = worst_late.max((stamp.nanos as i64 - host_step0).abs());
            }
        }
        assert_eq!(c.wraps(), 1);
        assert!(worst_late < 1_000_000, "mapping error {worst_late} ns");
        assert!((c.drift_ppm() - 200.0).abs() < 20.0, "drift {}", c.drift_ppm());
    }
}
