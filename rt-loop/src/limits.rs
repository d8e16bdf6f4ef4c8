//! Motion limits of thesis §8: v, ω, their accelerations and the wheel-speed bound.
//! Real-time safe: pure arithmetic on `Copy` state.

use shared_types::config::rt_loop::Limits;

use crate::kinematics::Drive;

/// Applies the limits cycle by cycle; remembers the last output for the acceleration bounds.
#[derive(Debug, Clone)]
pub struct Limiter {
    limits: Limits,
    drive: Drive,
    last_v: f64,
    last_omega: f64,
}

impl Limiter {
    /// A limiter at rest.
    pub fn new(limits: &Limits, drive: Drive) -> Limiter {
        Limiter { limits: limits.clone(), drive, last_v: 0.0, last_omega: 0.0 }
    }

    /// Limits a requested (v, ω) for a cycle of `dt` seconds: speed clamps, then the acceleration
    /// bounds a_max, α_max (thesis §8), then both scaled together so neither wheel exceeds the
    /// wheel-speed limit (keeps the curvature). Non-finite requests count as zero.
    pub fn apply(&mut self, v: f64, omega: f64, dt: f64) -> (f64, f64) {
        let l = &self.limits;
        let v = if v.is_finite() { v.clamp(-l.v_max_mps, l.v_max_mps) } else { 0.0 };
        let omega = if omega.is_finite() { omega.clamp(-l.omega_max_radps, l.omega_max_radps) } else { 0.0 };
        let dv = l.a_max_mps2 * dt;
        let domega = l.alpha_max_radps2 * dt;
        let mut v = v.clamp(self.last_v - dv, self.last_v + dv);
        let mut omega = omega.clamp(self.last_omega - domega, self.last_omega + domega);
        let wheels = self.drive.wheels_from_body(v, omega);
        let fastest = wheels.left.abs().max(wheels.right.abs());
        if fastest > l.wheel_speed_max_mps {
            let scale = l.wheel_speed_max_mps / fastest;
            v *= scale;
            omega *= scale;
        }
        self.last_v = v;
        self.last_omega = omega;
        (v, omega)
    }

    /// Forgets the motion: after a stop the duties are exactly neutral (thesis §2), so the next
    /// start ramps up from rest.
    pub fn reset(&mut self) {
        self.last_v = 0.0;
        self.last_omega = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis() -> Limiter {
        let limits = Limits {
            v_max_mps: 0.0225,
            a_max_mps2: 0.01125,
            omega_max_radps: 0.12162,
            alpha_max_radps2: 0.06081,
            wheel_speed_max_mps: 0.0675,
        };
        let drive = Drive { track_m: 0.37, wheel_radius_m: 0.085, gear_ratio: 14.0, motor_max_rpm: 140.0, pulses_per_motor_rev: 255.0 };
        Limiter::new(&limits, drive)
    }

    #[test]
    fn acceleration_is_bounded_then_speed_clamps() {
        let mut l = thesis();
        let (v, w) = l.apply(1.0, -1.0, 0.001);
        assert!((v - 0.01125e-3).abs() < 1e-15 && (w + 0.06081e-3).abs() < 1e-15, "{v} {w}");
        for _ in 0..10_000 {
            l.apply(1.0, -1.0, 0.001);
        }
        let (v, w) = l.apply(1.0, -1.0, 0.001);
        // Full v_max and ω_max: wheels 0.0225 ± 0.185·0.12162 = 0.0450 / 0.0000, within 0.0675.
        assert_eq!((v, w), (0.0225, -0.12162));
        let (v, _) = l.apply(f64::NAN, 0.0, 0.001);
        assert!((v - (0.0225 - 0.01125e-3)).abs() < 1e-12, "non-finite request decelerates: {v}");
    }

    #[test]
    fn wheel_speed_limit_scales_both() {
        let mut l = thesis();
        l.limits.wheel_speed_max_mps = 0.03;
        l.limits.a_max_mps2 = 1e3;
        l.limits.alpha_max_radps2 = 1e3;
        let (v, w) = l.apply(0.0225, 0.12162, 0.001);
        // Unscaled right wheel 0.0225 + 0.185·0.12162 = 0.0449997; scale 0.03/0.0449997.
        let scale = 0.03 / (0.0225 + 0.185 * 0.12162);
        assert!((v - 0.0225 * scale).abs() < 1e-12 && (w - 0.12162 * scale).abs() < 1e-12);
        l.reset();
        let (v, _) = l.apply(0.0, 0.0, 0.001);
        assert_eq!(v, 0.0);
    }
}
