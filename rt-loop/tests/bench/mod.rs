//! The closed-loop test bench shared by `closed_loop.rs` and `recorded_delays.rs`: a plant that
//! moves only 62–90 % of what it is told (thesis Table 6-1) through a first-order lag, the lab
//! path, and deterministic noise.

#![allow(dead_code)] // each test uses its part

use rt_loop::kinematics::Drive;
use shared_types::channels::{PathPoint, TimedPath};
use shared_types::Pose2;

pub const DT: f64 = 0.001;

/// Deterministic xorshift noise (no clock, no global state).
pub struct Noise(pub u64);
impl Noise {
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn symmetric(&mut self, half_width: f64) -> f64 {
        (2.0 * self.uniform() - 1.0) * half_width
    }
}

/// Thesis Table 6-1 (100 cm runs): fraction of the commanded travel the robot really made,
/// by |0.5 − duty|.
pub fn efficiency(duty: f64) -> f64 {
    const TABLE: [(f64, f64); 6] = [(0.05, 0.62), (0.10, 0.75), (0.15, 0.80), (0.20, 0.82), (0.30, 0.89), (0.40, 0.90)];
    let d = (0.5 - duty).abs();
    if d <= TABLE[0].0 {
        return TABLE[0].1;
    }
    for w in TABLE.windows(2) {
        if d <= w[1].0 {
            return w[0].1 + (d - w[0].0) / (w[1].0 - w[0].0) * (w[1].1 - w[0].1);
        }
    }
    TABLE[5].1
}

/// The IT1 plant of thesis §3: commanded wheel speeds × efficiency through a 0.3 s lag; the
/// right wheel 2 % weaker so straight runs drift (thesis: "a few cm with no pattern").
pub struct Plant {
    pub pose: Pose2,
    pub left: f64,
    pub right: f64,
    pub drive: Drive,
}

impl Plant {
    pub fn step(&mut self, duty_left: f64, duty_right: f64) -> f64 {
        let tau = 0.3;
        let want_l = self.drive.wheel_speed_from_duty(duty_left) * efficiency(duty_left);
        let want_r = self.drive.wheel_speed_from_duty(duty_right) * efficiency(duty_right) * 0.98;
        self.left += (want_l - self.left) * DT / tau;
        self.right += (want_r - self.right) * DT / tau;
        let v = 0.5 * (self.left + self.right);
        let omega = (self.right - self.left) / self.drive.track_m;
        let mid = self.pose.theta + 0.5 * omega * DT;
        self.pose = Pose2::new(self.pose.x + v * mid.cos() * DT, self.pose.y + v * mid.sin() * DT, self.pose.theta + omega * DT);
        omega
    }
}

/// From (0.5, 1.0) east below the pillar, north past the table's east end, to (2.0, 4.0)
/// (maps/make_lab.py), smoothed like thesis §7 and timed at `speed`.
pub fn lab_path(speed: f64) -> Box<TimedPath> {
    let corners: [(f64, f64); 5] = [(0.5, 1.0), (1.1, 0.9), (2.2, 1.5), (2.2, 3.2), (2.0, 4.0)];
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 0.01).ceil() as usize;
        for k in 0..n {
            let f = k as f64 / n as f64;
            pts.push((a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1)));
        }
    }
    pts.push(corners[corners.len() - 1]);
    for _ in 0..400 {
        for i in 1..pts.len() - 1 {
            let (p, q, r) = (pts[i - 1], pts[i], pts[i + 1]);
            pts[i] = (q.0 + 0.25 * (p.0 + r.0 - 2.0 * q.0), q.1 + 0.25 * (p.1 + r.1 - 2.0 * q.1));
        }
    }
    let mut path = Box::new(TimedPath::EMPTY);
    let mut t = 0.0;
    for (i, &(x, y)) in pts.iter().enumerate() {
        if i > 0 {
            let (px, py) = pts[i - 1];
            t += (x - px).hypot(y - py) / speed;
        }
        path.points[i] = PathPoint { x, y, t };
    }
    path.len = pts.len() as u32;
    path.plan_id = 1;
    path.theta_begin = (pts[1].1 - pts[0].1).atan2(pts[1].0 - pts[0].0);
    path.theta_end = std::f64::consts::FRAC_PI_2;
    path.goal = Pose2::new(2.0, 4.0, path.theta_end);
    assert!(path.check().is_ok());
    path
}

