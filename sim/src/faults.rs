//! `[[faults]]` of a scenario that act on the robot itself (issue 13): `kind = "kidnap"` picks the
//! robot up at scenario time `at_s` (and, with `after_m`, once the true robot has driven that far:
//! a kidnap while it drives, whatever its start-up took) and sets it down moved by (`dx`, `dy`, `dtheta`), in the
//! robot's own frame (`frame = "robot"`, the default: dx forward, dy left, REP 103) or in `map`
//! (`frame = "map"`). Nothing tells the robot: its perception must notice it is lost.

use serde::Deserialize;
use shared_types::config::Problems;
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    /// Move the true robot (the kidnapped-robot problem).
    Kidnap,
}

/// The frame a kidnap's displacement is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// `base` at the moment of the kidnap: dx forward, dy left, then turned by dtheta.
    #[default]
    Robot,
    /// `map`: x += dx, y += dy, θ += dtheta.
    Map,
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// What happens.
    pub kind: FaultKind,
    /// Scenario time it happens at the earliest (s, ≥ 0; default 0).
    #[serde(default)]
    pub at_s: f64,
    /// … and not before the true robot has driven this far (m, path length of its centre).
    #[serde(default)]
    pub after_m: Option<f64>,
    /// Displacement along x of `frame` (m).
    #[serde(default)]
    pub dx: f64,
    /// Displacement along y of `frame` (m).
    #[serde(default)]
    pub dy: f64,
    /// Turn (rad).
    #[serde(default)]
    pub dtheta: f64,
    /// The frame of (dx, dy).
    #[serde(default)]
    pub frame: Frame,
}

impl FaultConfig {
    /// The pose after the kidnap of a robot at `pose`.
    pub fn moved(&self, pose: Pose2) -> Pose2 {
        let moved = match self.frame {
            Frame::Robot => pose.compose(&Pose2::new(self.dx, self.dy, self.dtheta)),
            Frame::Map => Pose2::new(pose.x + self.dx, pose.y + self.dy, pose.theta + self.dtheta),
        };
        Pose2::new(moved.x, moved.y, wrap_angle(moved.theta))
    }
}

/// Records every bad value of `faults` under its key (`faults[1].at_s`), which the config loader
/// turns into the file's line.
pub fn validate(faults: &[FaultConfig], p: &mut Problems) {
    for (i, f) in faults.iter().enumerate() {
        let key = |k: &str| format!("faults[{i}].{k}");
        if !(f.at_s.is_finite() && f.at_s >= 0.0) {
            p.push(key("at_s"), format!("must be a finite time ≥ 0 s, got {}", f.at_s));
        }
        for (name, v) in [("dx", f.dx), ("dy", f.dy), ("dtheta", f.dtheta)] {
            p.finite(&key(name), v);
        }
        if let Some(d) = f.after_m.filter(|d| !(d.is_finite() && *d >= 0.0)) {
            p.push(key("after_m"), format!("must be a finite distance ≥ 0 m, got {d}"));
        }
        if f.dx.hypot(f.dy) > 100.0 {
            p.push(key("dx"), format!("a kidnap of {:.1} m is off any room (at most 100 m)", f.dx.hypot(f.dy)));
        }
    }
}

/// The faults of one run, in time order; [`Schedule::due`] hands each out once.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    pending: Vec<FaultConfig>,
}

impl Schedule {
    /// The scenario's faults (allocates; before the run).
    pub fn new(faults: &[FaultConfig]) -> Schedule {
        let mut pending = faults.to_vec();
        // Latest first, so the next due one is popped from the end.
        pending.sort_by(|a, b| b.at_s.total_cmp(&a.at_s));
        Schedule { pending }
    }

    /// The next fault due at scenario time `t` with the true robot `driven_m` along its way, if
    /// any (no allocation). One waiting for its distance holds the later ones back.
    pub fn due(&mut self, t: f64, driven_m: f64) -> Option<FaultConfig> {
        if self.pending.last().is_some_and(|f| f.at_s <= t && f.after_m.is_none_or(|d| driven_m >= d)) {
            self.pending.pop()
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kidnap(frame: Frame) -> FaultConfig {
        FaultConfig { kind: FaultKind::Kidnap, at_s: 1.0, after_m: None, dx: 0.0, dy: 0.8, dtheta: std::f64::consts::FRAC_PI_2, frame }
    }

    #[test]
    fn robot_frame_is_sideways_of_the_heading_map_frame_is_not() {
        let pose = Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let r = kidnap(Frame::Robot).moved(pose);
        // Facing +y, "left" is −x.
        assert!((r.x - 0.2).abs() < 1e-9 && (r.y - 1.0).abs() < 1e-9, "{r:?}");
        assert!((r.theta - std::f64::consts::PI).abs() < 1e-9);
        let m = kidnap(Frame::Map).moved(pose);
        assert!((m.x - 1.0).abs() < 1e-9 && (m.y - 1.8).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn schedule_hands_out_each_fault_once_in_time_order() {
        let mut late = kidnap(Frame::Map);
        late.at_s = 5.0;
        let mut s = Schedule::new(&[late, kidnap(Frame::Robot)]);
        assert!(s.due(0.5, 0.0).is_none());
        assert_eq!(s.due(1.0, 0.0).map(|f| f.frame), Some(Frame::Robot));
        assert!(s.due(4.0, 0.0).is_none());
        assert_eq!(s.due(6.0, 0.0).map(|f| f.frame), Some(Frame::Map));
        assert!(s.due(7.0, 0.0).is_none());
    }

    #[test]
    fn a_kidnap_after_a_distance_waits_for_the_robot_to_drive_it() {
        let mut k = kidnap(Frame::Robot);
        k.after_m = Some(0.3);
        let mut s = Schedule::new(&[k]);
        assert!(s.due(10.0, 0.29).is_none(), "not driven far enough");
        assert!(s.due(10.0, 0.31).is_some());
        assert!(s.due(11.0, 1.0).is_none(), "once");
    }
}
