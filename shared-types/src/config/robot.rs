//! `configs/robot.toml`: the robot's body, drive and sensor mount (thesis §1–§4).

use std::path::Path;

use serde::Deserialize;

use super::{Problems, Validate};
use crate::Pose2;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Body dimensions.
    pub geometry: Geometry,
    /// Wheels, gears, motors, encoders.
    pub drive: Drive,
    /// Where the laser sits on the robot.
    pub laser: LaserMount,
}

/// `[geometry]`: the body, thesis §1. `base` is the midpoint of the driven wheels.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Distance between the driven wheels, B1 (m).
    pub track_m: f64,
    /// Overall width, B (m).
    pub width_m: f64,
    /// Overall length (m).
    pub length_m: f64,
    /// x of the footprint's centre in `base` (m); 0 when the axle is at mid-length.
    pub footprint_center_x_m: f64,
}

/// `[drive]`: wheels and motors, thesis §1–§3.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    /// Wheel radius r (m).
    pub wheel_radius_m: f64,
    /// Gear ratio i, motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Motor speed at duty 0 (full forward), n_max (rpm).
    pub motor_max_rpm: f64,
    /// Encoder pulses per motor revolution.
    pub encoder_pulses_per_motor_rev: u32,
}

/// `[laser]`: the laser's mount pose in `base`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserMount {
    /// Forward offset (m).
    pub x_m: f64,
    /// Left offset (m).
    pub y_m: f64,
    /// Yaw (rad).
    pub yaw_rad: f64,
}

impl LaserMount {
    /// `base_from_laser` as a pose.
    pub fn base_from_laser(&self) -> Pose2 {
        Pose2::new(self.x_m, self.y_m, self.yaw_rad)
    }
}

impl Drive {
    /// Wheel speed at duty 0, m/s: n_max·2πr/(60·i) (thesis §2).
    pub fn max_wheel_speed_mps(&self) -> f64 {
        self.motor_max_rpm * 2.0 * std::f64::consts::PI * self.wheel_radius_m / (60.0 * self.gear_ratio)
    }
}

impl Validate for RobotConfig {
    fn validate(&self, _base_dir: &Path, p: &mut Problems) {
        let g = &self.geometry;
        p.positive("geometry.track_m", g.track_m);
        p.positive("geometry.width_m", g.width_m);
        p.positive("geometry.length_m", g.length_m);
        p.finite("geometry.footprint_center_x_m", g.footprint_center_x_m);
        if g.track_m.is_finite() && g.width_m.is_finite() && g.track_m > g.width_m {
            p.push("geometry.track_m", format!("wheel track {} m is wider than the body ({} m)", g.track_m, g.width_m));
        }
        let d = &self.drive;
        p.positive("drive.wheel_radius_m", d.wheel_radius_m);
        p.positive("drive.gear_ratio", d.gear_ratio);
        p.positive("drive.motor_max_rpm", d.motor_max_rpm);
        if d.encoder_pulses_per_motor_rev == 0 {
            p.push("drive.encoder_pulses_per_motor_rev", "must be > 0");
        }
        let l = &self.laser;
        p.finite("laser.x_m", l.x_m);
        p.finite("laser.y_m", l.y_m);
        p.in_range("laser.yaw_rad", l.yaw_rad, -std::f64::consts::PI, std::f64::consts::PI);
    }
}
