//! Differential drive and the PWM duty equation (thesis §1–§3). Real-time safe: pure arithmetic.

use shared_types::config::RobotConfig;

/// Wheel speeds of the two driven wheels, m/s, positive forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelSpeeds {
    /// Left wheel.
    pub left: f64,
    /// Right wheel.
    pub right: f64,
}

/// The robot's drive geometry as the cycle needs it, taken from `robot.toml` once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Wheel track B1, m.
    pub track_m: f64,
    /// Wheel radius r, m.
    pub wheel_radius_m: f64,
    /// Gear ratio i (motor turns per wheel turn).
    pub gear_ratio: f64,
    /// Motor speed at duty 0, n_max, rpm.
    pub motor_max_rpm: f64,
    /// Encoder pulses per motor revolution (255, thesis §3).
    pub pulses_per_motor_rev: f64,
}

impl Drive {
    /// The drive of `robot.toml`.
    pub fn from_config(robot: &RobotConfig) -> Drive {
        Drive {
            track_m: robot.geometry.track_m,
            wheel_radius_m: robot.drive.wheel_radius_m,
            gear_ratio: robot.drive.gear_ratio,
            motor_max_rpm: robot.drive.motor_max_rpm,
            pulses_per_motor_rev: f64::from(robot.drive.encoder_pulses_per_motor_rev),
        }
    }

    /// Inverse kinematics, thesis §1: `v_R = v + (B1/2)·ω`, `v_L = v − (B1/2)·ω`.
    pub fn wheels_from_body(&self, v: f64, omega: f64) -> WheelSpeeds {
        let half = 0.5 * self.track_m * omega;
        WheelSpeeds { left: v - half, right: v + half }
    }

    /// Forward kinematics, thesis §1: `v = (v_R + v_L)/2`, `ω = (v_R − v_L)/B1`.
    pub fn body_from_wheels(&self, wheels: WheelSpeeds) -> (f64, f64) {
        (0.5 * (wheels.right + wheels.left), (wheels.right - wheels.left) / self.track_m)
    }

    /// Duty for one wheel, thesis §2: `PWM = 0.5 − 0.5·i·60·v_w / (n_max·2π·r)`, clamped to [0, 1].
    /// 0.5 is standstill; below 0.5 forward.
    pub fn duty_from_wheel_speed(&self, wheel_speed: f64) -> f64 {
        let motor_rpm = self.gear_ratio * 60.0 * wheel_speed / (2.0 * std::f64::consts::PI * self.wheel_radius_m);
        (0.5 - 0.5 * motor_rpm / self.motor_max_rpm).clamp(0.0, 1.0)
    }

    /// The inverse of [`Drive::duty_from_wheel_speed`] (unclamped): what a duty commands, m/s.
    pub fn wheel_speed_from_duty(&self, duty: f64) -> f64 {
        let motor_rpm = (0.5 - duty) / 0.5 * self.motor_max_rpm;
        motor_rpm * 2.0 * std::f64::consts::PI * self.wheel_radius_m / (self.gear_ratio * 60.0)
    }

    /// Wheel travel per encoder pulse, m: 2πr / (pulses·i) (thesis §3, 3570 pulses per wheel turn).
    pub fn metres_per_pulse(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.wheel_radius_m / (self.pulses_per_motor_rev * self.gear_ratio)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_drive() -> Drive {
        Drive { track_m: 0.370, wheel_radius_m: 0.085, gear_ratio: 14.0, motor_max_rpm: 140.0, pulses_per_motor_rev: 255.0 }
    }

    #[test]
    fn thesis_wheel_speed_gives_thesis_duty() {
        // Thesis §1: 67.5 mm/s ↔ 12.08 % duty. By hand: rpm = 14·60·0.0675/(2π·0.085) = 106.17,
        // duty = 0.5 − 0.5·106.17/140 = 0.12082.
        let d = thesis_drive();
        let duty = d.duty_from_wheel_speed(0.0675);
        assert!((duty - 0.1208).abs() < 5e-5, "{duty}");
        assert!((d.wheel_speed_from_duty(duty) - 0.0675).abs() < 1e-12);
        assert_eq!(d.duty_from_wheel_speed(0.0), 0.5);
        // Backward is above 0.5, symmetric.
        assert!((d.duty_from_wheel_speed(-0.0675) - (1.0 - 0.1208)).abs() < 5e-5);
    }

    #[test]
    fn duty_is_clamped() {
        let d = thesis_drive();
        assert_eq!(d.duty_from_wheel_speed(10.0), 0.0);
        assert_eq!(d.duty_from_wheel_speed(-10.0), 1.0);
    }

    #[test]
    fn inverse_and_forward_kinematics_by_hand() {
        let d = thesis_drive();
        // v = 0.0225, ω = 0.1216: v_R = 0.0225 + 0.185·0.1216 = 0.044996, v_L = 0.000004.
        let w = d.wheels_from_body(0.0225, 0.1216);
        assert!((w.right - 0.044996).abs() < 1e-9 && (w.left - 0.000004).abs() < 1e-9, "{w:?}");
        let (v, omega) = d.body_from_wheels(w);
        assert!((v - 0.0225).abs() < 1e-12 && (omega - 0.1216).abs() < 1e-12);
    }

    #[test]
    fn encoder_pulse_length() {
        // 3570 pulses per wheel turn of 2π·0.085 m = 0.53407 m → 0.1496 mm per pulse.
        assert!((thesis_drive().metres_per_pulse() - 0.534_07 / 3570.0).abs() < 1e-8);
    }
}
