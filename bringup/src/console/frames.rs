//! What the page is sent, as JSON text frames: `hello` (map, footprint) once per connection,
//! `state` at 25 Hz, `scan` per scan, `path` per plan, `summary` when a run ends.
//! Numbers are rounded to what a screen can show (mm, mrad) to keep frames small.

use serde_json::{json, Value};
use shared_types::channels::{safety::flags, status::reason, PoseFix, Safety, ScanRecord, Status, TimedPath, Truth};
use shared_types::config::RobotConfig;
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, RunState, Stamp};

use shared_types::stats::percentile;

/// Points of a path sent to the page at most (a 5002-point path is decimated evenly).
const PATH_POINTS_MAX: usize = 400;

fn mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn pose(p: Pose2) -> Value {
    json!([mm(p.x), mm(p.y), mm(p.theta)])
}

/// The status reason code as a word (`shared_types::channels::status::reason::name`).
pub fn reason_name(code: u32) -> &'static str {
    reason::name(code)
}

/// The `hello` frame: the map as one character per cell (`0` free, `1` occupied, `2` unknown,
/// rows from the bottom as in the grid), the footprint and the laser mount.
pub fn hello(grid: &OccupancyGrid, robot: &RobotConfig, prefix: &str, token_required: bool) -> String {
    let cells: String = grid.cells.iter().map(|&v| if v < 0 { '2' } else if v >= 50 { '1' } else { '0' }).collect();
    let g = &robot.geometry;
    json!({
        "t": "hello", "prefix": prefix, "token_required": token_required,
        // Teleop from the console is not wired to rt-loop's Manual state yet (issue #12: `robot teleop`
        // drives); the page hides its pad until then.
        "teleop": false,
        "map": { "width": grid.width, "height": grid.height, "resolution": grid.resolution, "origin": pose(grid.origin), "cells": cells },
        "footprint": { "length_m": g.length_m, "width_m": g.width_m, "center_x_m": g.footprint_center_x_m },
        "laser": pose(robot.laser.base_from_laser()),
    })
    .to_string()
}

/// The beams of a scan as `map` points (flat x, y list), from the raw ranges: error codes
/// (< 20 mm) dropped; the beam's end is placed with the scan's matched pose.
pub fn scan(record: &ScanRecord, base_from_laser: Pose2) -> String {
    let map_from_laser = record.pose_in_map.compose(&base_from_laser);
    let n = (record.ranges_len as usize).min(record.ranges_mm.len());
    let mut points = Vec::with_capacity(2 * n);
    for (i, &range_mm) in record.ranges_mm[..n].iter().enumerate() {
        if range_mm < 20 {
            continue;
        }
        let angle = record.angle_min + i as f64 * record.angle_increment;
        let r = f64::from(range_mm) / 1000.0;
        let (x, y) = map_from_laser.transform_point(r * angle.cos(), r * angle.sin());
        points.push(mm(x));
        points.push(mm(y));
    }
    let k = (record.obstacles_len as usize).min(record.obstacles.len());
    let obstacles: Vec<f64> = record.obstacles[..k].iter().flat_map(|p| [mm(f64::from(p[0])), mm(f64::from(p[1]))]).collect();
    json!({
        "t": "scan", "seq": record.seq, "pose": pose(record.pose_in_map), "localized": record.localized,
        "rms_m": record.rms_m.is_finite().then_some(record.rms_m), "points": points, "obstacles": obstacles,
    })
    .to_string()
}

/// The `path` frame of a plan, decimated to at most [`PATH_POINTS_MAX`] points (ends kept).
pub fn path(plan: &TimedPath) -> String {
    let valid = plan.valid_points();
    let stride = valid.len().div_ceil(PATH_POINTS_MAX).max(1);
    let mut points: Vec<f64> = valid.iter().step_by(stride).flat_map(|p| [mm(p.x), mm(p.y)]).collect();
    if let Some(last) = valid.last() {
        if !(valid.len() - 1).is_multiple_of(stride) {
            points.extend([mm(last.x), mm(last.y)]);
        }
    }
    json!({ "t": "path", "plan_id": plan.plan_id, "goal": pose(plan.goal), "points": points }).to_string()
}

/// Everything the hub knows now, for the `state` frame and the run summary.
#[derive(Debug, Default)]
pub struct Live {
    /// Newest odometry pose and its stamp.
    pub odometry: Option<(Stamp, Pose2)>,
    /// Newest rt-loop status.
    pub status: Option<Status>,
    /// Newest perception heartbeat.
    pub safety: Option<Safety>,
    /// Newest pose fix.
    pub pose_fix: Option<PoseFix>,
    /// Newest simulator truth (simulation only).
    pub truth: Option<Truth>,
    /// Recent loop wake latencies (wake − deadline), µs; a bounded window.
    pub wake_us: Vec<f64>,
    /// Recent scan received → pose fix published, ms; a bounded window.
    pub scan_to_fix_ms: Vec<f64>,
    /// Plans seen.
    pub plan_ids: Vec<u64>,
}

/// Keeps the newest `max` values of `window` after pushing.
pub fn push_bounded(window: &mut Vec<f64>, values: impl IntoIterator<Item = f64>, max: usize) {
    window.extend(values);
    if window.len() > max {
        let excess = window.len() - max;
        window.drain(..excess);
    }
}

fn age_ms(now: Stamp, then: Stamp) -> Option<f64> {
    (!then.is_zero()).then(|| (now.secs_since(then) * 1e3).round())
}

impl Live {
    /// The run state rt-loop reports.
    pub fn run_state(&self) -> Option<RunState> {
        self.status.and_then(|s| RunState::from_u8(s.run_state))
    }

    /// The robot's pose: the newest odometry, else the status's.
    pub fn robot_pose(&self) -> Option<Pose2> {
        self.odometry.map(|(_, p)| p).or(self.status.map(|s| s.pose_in_map))
    }

    /// The `state` frame.
    pub fn state(&self, now: Stamp) -> String {
        let status = self.status;
        let safety = self.safety;
        let flag = |bit: u32| safety.map(|s| s.flags & bit != 0);
        json!({
            "t": "state",
            "pose": self.robot_pose().map(pose),
            "pose_age_ms": self.odometry.and_then(|(stamp, _)| age_ms(now, stamp)),
            "truth": self.truth.map(|t| pose(t.pose_in_map)),
            "collisions": self.truth.map(|t| t.collisions),
            "state": self.run_state().map(RunState::name),
            "reason": status.map(|s| reason_name(s.reason)),
            "rt_age_ms": status.and_then(|s| age_ms(now, s.stamp)),
            "goal": status.filter(|s| s.has_goal).map(|s| pose(s.goal)),
            "plan_id": status.map(|s| s.plan_id),
            "perception": {
                "age_ms": safety.and_then(|s| age_ms(now, s.publish_stamp)),
                "localized": flag(flags::LOCALIZED), "lidar_ok": flag(flags::LIDAR_OK),
                "no_path": flag(flags::NO_PATH), "obstacle_on_path": flag(flags::OBSTACLE_ON_PATH),
                "too_close": safety.map(|s| s.too_close), "nearest_m": safety.map(|s| mm(s.nearest_m)),
            },
            "figures": {
                "wake_p99_us": percentile(&self.wake_us, 0.99).map(f64::round),
                "overruns": status.map(|s| s.overruns),
                "cycles": status.map(|s| s.cycles),
                "scan_to_fix_p99_ms": percentile(&self.scan_to_fix_ms, 0.99).map(|v| (v * 10.0).round() / 10.0),
                "fix_age_ms": self.pose_fix.and_then(|f| age_ms(now, f.scan_stamp)),
            },
        })
        .to_string()
    }
}

/// What a run looked like from its first moving state on; turned into the `summary` frame.
#[derive(Debug, Clone, Copy)]
pub struct RunStart {
    /// When the robot started moving.
    pub stamp: Stamp,
    /// Collisions counted by the simulator before it.
    pub collisions: u32,
    /// Loop overruns before it.
    pub overruns: u64,
    /// Plans seen before it.
    pub plans: usize,
}

/// The `summary` frame of a run that ended in `state`.
pub fn summary(live: &Live, start: &RunStart, driven_m: f64, state: RunState, now: Stamp) -> String {
    let status = live.status.unwrap_or_default();
    let pose_now = live.truth.map(|t| t.pose_in_map).or(live.robot_pose()).unwrap_or_default();
    let goal = status.has_goal.then_some(status.goal);
    json!({
        "t": "summary",
        "outcome": state.name(), "reason": reason_name(status.reason),
        "time_s": (now.secs_since(start.stamp) * 10.0).round() / 10.0,
        "driven_m": mm(driven_m),
        "final_position_error_m": goal.map(|g| mm(g.distance_to(&pose_now))),
        "final_heading_error_deg": goal.map(|g| (shared_types::geometry::wrap_angle(pose_now.theta - g.theta).abs().to_degrees() * 10.0).round() / 10.0),
        "pose_from": if live.truth.is_some() { "sim truth" } else { "rt-loop model" },
        "collisions": live.truth.map(|t| t.collisions.saturating_sub(start.collisions)),
        "overruns": status.overruns.saturating_sub(start.overruns),
        "replans": live.plan_ids.len().saturating_sub(start.plans + 1),
        "scan_to_fix_p99_ms": percentile(&live.scan_to_fix_ms, 0.99),
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::channels::PathPoint;

    #[test]
    fn path_is_decimated_with_both_ends_kept() {
        let mut plan = Box::new(TimedPath::EMPTY);
        plan.plan_id = 3;
        plan.len = 1001;
        for (i, p) in plan.points[..1001].iter_mut().enumerate() {
            *p = PathPoint { x: i as f64 * 0.01, y: 1.0, t: i as f64 };
        }
        let v: Value = serde_json::from_str(&path(&plan)).unwrap();
        let points = v["points"].as_array().unwrap();
        assert!(points.len() / 2 <= PATH_POINTS_MAX + 1, "{} points", points.len() / 2);
        assert_eq!((points[0].as_f64(), points[points.len() - 2].as_f64()), (Some(0.0), Some(10.0)));
        assert_eq!(v["plan_id"], 3);
    }

    #[test]
    fn scan_points_are_placed_in_the_map_and_error_codes_dropped() {
        let mut record = Box::new(ScanRecord::EMPTY);
        record.ranges_len = 3;
        record.ranges_mm[..3].copy_from_slice(&[1000, 7, 2000]);
        record.angle_min = 0.0;
        record.angle_increment = std::f64::consts::FRAC_PI_2 / 2.0;
        record.pose_in_map = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let v: Value = serde_json::from_str(&scan(&record, Pose2::new(0.1, 0.0, 0.0))).unwrap();
        let p: Vec<f64> = v["points"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        // Beam 0: 1 m straight ahead of a laser 0.1 m in front of a robot facing +y.
        assert_eq!(p.len(), 4, "the error code is dropped: {p:?}");
        assert!((p[0] - 1.0).abs() < 1e-9 && (p[1] - 3.1).abs() < 1e-9, "{p:?}");
        // Beam 2 at +90° in the laser: towards −x.
        assert!((p[2] + 1.0).abs() < 1e-9 && (p[3] - 2.1).abs() < 1e-9, "{p:?}");
    }
}
