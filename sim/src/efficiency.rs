//! How much of the commanded wheel motion reaches the floor, by speed: thesis Table 6-1 (§3).
//! At each duty the robot was driven until the encoders said 95 / 195 / 295 cm and the tape measure
//! said less. One efficiency per row (the ratio true ÷ encoder that keeps all three runs closest,
//! minimax) keyed by the row's wheel speed; linear in between, held beyond the slowest and fastest.

use shared_types::config::robot::Drive;

/// Table 6-1: duty, then (encoder m, tape-measure m) for the 100 / 200 / 300 cm runs.
pub const TABLE_6_1: [(f64, [(f64, f64); 3]); 6] = [
    (0.45, [(0.95, 0.62), (1.95, 1.27), (2.95, 1.90)]),
    (0.40, [(0.95, 0.75), (1.95, 1.54), (2.95, 2.34)]),
    (0.35, [(0.95, 0.80), (1.95, 1.66), (2.95, 2.52)]),
    (0.30, [(0.95, 0.82), (1.95, 1.735), (2.95, 2.635)]),
    (0.20, [(0.95, 0.89), (1.95, 1.80), (2.95, 2.75)]),
    (0.10, [(0.95, 0.90), (1.95, 1.84), (2.95, 2.79)]),
];

/// Wheel speed commanded by `duty` (m/s, positive forward): the inverse of thesis §2,
/// rpm = (0.5 − duty)·n_max/0.5, v_w = rpm·2πr/(60·i).
pub fn duty_to_wheel_speed(drive: &Drive, duty: f64) -> f64 {
    let rpm = (0.5 - duty.clamp(0.0, 1.0)) / 0.5 * drive.motor_max_rpm;
    rpm * 2.0 * std::f64::consts::PI * drive.wheel_radius_m / (60.0 * drive.gear_ratio)
}

/// The efficiency of one Table 6-1 row: the ratio minimising the worst error of its three runs.
pub fn row_efficiency(runs: &[(f64, f64); 3]) -> f64 {
    let worst = |eta: f64| runs.iter().map(|(enc, real)| (eta * enc - real).abs()).fold(0.0, f64::max);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    // The worst error is convex in eta: ternary search.
    for _ in 0..100 {
        let (a, b) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if worst(a) < worst(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    0.5 * (lo + hi)
}

/// Efficiency as a function of wheel speed.
#[derive(Debug, Clone, PartialEq)]
pub struct EfficiencyCurve {
    /// (wheel speed m/s, efficiency), speeds increasing.
    points: Vec<(f64, f64)>,
}

impl EfficiencyCurve {
    /// From `[duty, efficiency]` rows (duty < 0.5 forward), or Table 6-1 when `rows` is empty.
    pub fn new(drive: &Drive, rows: &[[f64; 2]]) -> EfficiencyCurve {
        let mut points: Vec<(f64, f64)> = if rows.is_empty() {
            TABLE_6_1.iter().map(|(duty, runs)| (duty_to_wheel_speed(drive, *duty), row_efficiency(runs))).collect()
        } else {
            rows.iter().map(|&[duty, eta]| (duty_to_wheel_speed(drive, duty), eta)).collect()
        };
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        EfficiencyCurve { points }
    }

    /// Fraction of the wheel motion at `speed` (m/s, either sign) that moves the robot.
    pub fn at(&self, speed: f64) -> f64 {
        let s = speed.abs();
        let (Some(first), Some(last)) = (self.points.first(), self.points.last()) else { return 1.0 };
        if s <= first.0 {
            return first.1;
        }
        if s >= last.0 {
            return last.1;
        }
        for w in self.points.windows(2) {
            let ((s0, e0), (s1, e1)) = (w[0], w[1]);
            if s <= s1 {
                return e0 + (e1 - e0) * (s - s0) / (s1 - s0);
            }
        }
        last.1
    }
}
