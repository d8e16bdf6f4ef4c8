//! Each channel payload as the JSON message the recording holds (schemas in `schemas.rs`). Field
//! names are the payload's own, so the recording reads like the Rust types; stamps stay integer
//! nanoseconds on CLOCK_MONOTONIC so that no timing is rounded away.

use serde_json::{json, Value};
use shared_types::channels::{
    Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, ScanRecord, Status, TimedPath, TimingBatch, Truth,
};
use shared_types::{Channel, Pose2, Stamp};

use super::schemas;

/// A payload the recorder knows how to write.
pub trait Recordable: Channel + Copy {
    /// The schema's name (`foxglove.LaserScan`, `robot.Status`, …).
    fn schema_name() -> &'static str;
    /// The JSON Schema.
    fn schema() -> Value;
    /// The message's own stamp: its MCAP log time.
    fn log_time(&self) -> Stamp;
    /// The message.
    fn to_json(&self) -> Value;
    /// `map_from_base` at a stamp, for the `tf` topic (only odometry has one).
    fn map_from_base(&self) -> Option<(Stamp, Pose2)> {
        None
    }
    /// A few figures of the message for a viewer's plots (only the timing batch has them; the
    /// live server publishes them as `robot/timing_summary`).
    fn summary(&self) -> Option<Value> {
        None
    }
}

/// Foxglove's `time`: seconds and nanoseconds.
pub fn fox_time(stamp: Stamp) -> Value {
    json!({ "sec": stamp.nanos / 1_000_000_000, "nsec": stamp.nanos % 1_000_000_000 })
}

/// A planar pose as Foxglove's 3-D `Pose` (rotation about z).
pub fn fox_pose(pose: Pose2) -> Value {
    let half = pose.theta * 0.5;
    json!({ "position": { "x": pose.x, "y": pose.y, "z": 0.0 },
            "orientation": { "x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos() } })
}

fn pose2(pose: Pose2) -> Value {
    json!({ "x": pose.x, "y": pose.y, "theta": pose.theta })
}

/// `foxglove.FrameTransform` of `child` in `parent` at `stamp`.
pub fn frame_transform(stamp: Stamp, parent: &str, child: &str, pose: Pose2) -> Value {
    let half = pose.theta * 0.5;
    json!({ "timestamp": fox_time(stamp), "parent_frame_id": parent, "child_frame_id": child,
            "translation": { "x": pose.x, "y": pose.y, "z": 0.0 },
            "rotation": { "x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos() } })
}

fn pose_in_frame(stamp: Stamp, pose: Pose2, mut extra: Value) -> Value {
    if let Value::Object(map) = &mut extra {
        map.insert("timestamp".into(), fox_time(stamp));
        map.insert("frame_id".into(), json!("map"));
        map.insert("pose".into(), fox_pose(pose));
    }
    extra
}

impl Recordable for Odometry {
    fn schema_name() -> &'static str {
        "foxglove.PoseInFrame"
    }
    fn schema() -> Value {
        schemas::odometry()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        pose_in_frame(self.stamp, self.pose_in_map, json!({
            "stamp": self.stamp.nanos, "pose_in_map": pose2(self.pose_in_map), "v": self.v,
            "omega": self.omega, "seq": self.seq, "run_state": self.run_state }))
    }
    fn map_from_base(&self) -> Option<(Stamp, Pose2)> {
        Some((self.stamp, self.pose_in_map))
    }
}

impl Recordable for PoseFix {
    fn schema_name() -> &'static str {
        "foxglove.PoseInFrame"
    }
    fn schema() -> Value {
        schemas::pose_fix()
    }
    fn log_time(&self) -> Stamp {
        self.publish_stamp
    }
    fn to_json(&self) -> Value {
        pose_in_frame(self.scan_stamp, self.pose_in_map, json!({
            "scan_stamp": self.scan_stamp.nanos, "scan_received_stamp": self.scan_received_stamp.nanos,
            "publish_stamp": self.publish_stamp.nanos, "pose_in_map": pose2(self.pose_in_map),
            "rms_m": self.rms_m, "inlier_ratio": self.inlier_ratio, "seq": self.seq, "degenerate": self.degenerate }))
    }
}

impl Recordable for Truth {
    fn schema_name() -> &'static str {
        "foxglove.PoseInFrame"
    }
    fn schema() -> Value {
        schemas::truth()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        pose_in_frame(self.stamp, self.pose_in_map, json!({
            "stamp": self.stamp.nanos, "pose_in_map": pose2(self.pose_in_map), "v": self.v, "omega": self.omega,
            "clearance_m": self.clearance_m, "min_clearance_m": self.min_clearance_m, "collisions": self.collisions,
            "last_collision_stamp": self.last_collision_stamp.nanos, "scenario_time_s": self.scenario_time_s,
            "duty_left": self.duty_left, "duty_right": self.duty_right }))
    }
}

impl Recordable for ScanRecord {
    fn schema_name() -> &'static str {
        "foxglove.LaserScan"
    }
    fn schema() -> Value {
        schemas::scan()
    }
    fn log_time(&self) -> Stamp {
        self.scan_stamp
    }
    fn to_json(&self) -> Value {
        let ranges_mm = &self.ranges_mm[..(self.ranges_len as usize).min(self.ranges_mm.len())];
        // Below DMIN (20 mm) the URG sends error codes, not distances: 0 draws nothing useful
        // but keeps the beam's index; the raw code stays in `ranges_mm`.
        let ranges: Vec<f64> = ranges_mm.iter().map(|&mm| if mm < 20 { 0.0 } else { f64::from(mm) * 1e-3 }).collect();
        let points = &self.points[..(self.points_len as usize).min(self.points.len())];
        let obstacles = &self.obstacles[..(self.obstacles_len as usize).min(self.obstacles.len())];
        let end_angle = self.angle_min + self.angle_increment * (ranges.len().max(1) - 1) as f64;
        json!({
            "timestamp": fox_time(self.scan_stamp), "frame_id": "laser", "pose": fox_pose(Pose2::default()),
            "start_angle": self.angle_min, "end_angle": end_angle, "ranges": ranges, "intensities": [],
            // Exact, for replay: end_angle is derived and may round.
            "angle_min": self.angle_min, "angle_increment": self.angle_increment,
            "scan_stamp": self.scan_stamp.nanos, "decoded_stamp": self.decoded_stamp.nanos,
            "publish_stamp": self.publish_stamp.nanos, "guess_in_map": pose2(self.guess_in_map),
            "pose_in_map": pose2(self.pose_in_map), "decode_ns": self.decode_ns, "filter_ns": self.filter_ns,
            "icp_ns": self.icp_ns, "plan_ns": self.plan_ns, "seq": self.seq, "sensor_ms": self.sensor_ms,
            "rms_m": self.rms_m, "localized": self.localized, "ranges_mm": ranges_mm,
            "points": points, "obstacles": obstacles,
        })
    }
}

impl Recordable for TimedPath {
    fn schema_name() -> &'static str {
        "foxglove.SceneUpdate"
    }
    fn schema() -> Value {
        schemas::path()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        let points = self.valid_points();
        let line_points: Vec<Value> = points.iter().map(|p| json!({ "x": p.x, "y": p.y, "z": 0.0 })).collect();
        let timed: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.t]).collect();
        let line = json!({
            "type": 0, "pose": fox_pose(Pose2::default()), "thickness": 0.02, "scale_invariant": false,
            "points": line_points, "color": { "r": 0.1, "g": 0.8, "b": 0.2, "a": 1.0 }, "colors": [], "indices": [] });
        let entity = json!({
            "timestamp": fox_time(self.stamp), "frame_id": "map", "id": "path",
            "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": false,
            "metadata": [{ "key": "plan_id", "value": self.plan_id.to_string() }],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
            "lines": [line] });
        json!({ "deletions": [], "entities": [entity], "plan_id": self.plan_id, "stamp": self.stamp.nanos,
                "goal": pose2(self.goal), "theta_begin": self.theta_begin, "theta_end": self.theta_end,
                "timed_points": timed })
    }
}

impl Recordable for TimingBatch {
    fn schema_name() -> &'static str {
        "robot.TimingBatch"
    }
    fn schema() -> Value {
        schemas::timing()
    }
    fn log_time(&self) -> Stamp {
        // The batch exists once its last cycle is done.
        self.valid_records().last().map(|r| r.compute_end).unwrap_or(Stamp::ZERO)
    }
    fn to_json(&self) -> Value {
        let records: Vec<Value> = self
            .valid_records()
            .iter()
            .map(|r| json!({
                "deadline": r.deadline.nanos, "wake": r.wake.nanos, "compute_end": r.compute_end.nanos,
                "pose_fix_scan_stamp": r.pose_fix_scan_stamp.nanos, "pose_fix_publish_stamp": r.pose_fix_publish_stamp.nanos,
                "safety_scan_stamp": r.safety_scan_stamp.nanos, "cycle": r.cycle, "applied_pose_fix_seq": r.applied_pose_fix_seq }))
            .collect();
        json!({ "records": records })
    }
    fn summary(&self) -> Option<Value> {
        let records = self.valid_records();
        let last = records.last()?;
        let us = |a: Stamp, b: Stamp| a.nanos.saturating_sub(b.nanos) as f64 * 1e-3;
        let wake: Vec<f64> = records.iter().map(|r| us(r.wake, r.deadline)).collect();
        let compute: Vec<f64> = records.iter().map(|r| us(r.compute_end, r.wake)).collect();
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        // Thesis §8's dead time as rt-loop sees it: the newest fix's scan stamp to this cycle.
        let fix_age_ms = (!last.pose_fix_scan_stamp.is_zero()).then(|| us(last.compute_end, last.pose_fix_scan_stamp) * 1e-3);
        Some(json!({
            "stamp": last.compute_end.nanos, "cycles": records.len(), "last_cycle": last.cycle,
            "wake_latency_max_us": max(&wake), "wake_latency_mean_us": wake.iter().sum::<f64>() / wake.len() as f64,
            "compute_max_us": max(&compute), "pose_fix_age_ms": fix_age_ms }))
    }
}

impl Recordable for Safety {
    fn schema_name() -> &'static str {
        "robot.Safety"
    }
    fn schema() -> Value {
        schemas::safety()
    }
    fn log_time(&self) -> Stamp {
        self.publish_stamp
    }
    fn to_json(&self) -> Value {
        json!({ "scan_stamp": self.scan_stamp.nanos, "publish_stamp": self.publish_stamp.nanos,
                "nearest_m": self.nearest_m, "beams_inside": self.beams_inside, "flags": self.flags,
                "seq": self.seq, "too_close": self.too_close })
    }
}

impl Recordable for Command {
    fn schema_name() -> &'static str {
        "robot.Command"
    }
    fn schema() -> Value {
        schemas::command()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        json!({ "stamp": self.stamp.nanos, "pose_in_map": pose2(self.pose_in_map), "seq": self.seq, "kind": self.kind })
    }
}

impl Recordable for Status {
    fn schema_name() -> &'static str {
        "robot.Status"
    }
    fn schema() -> Value {
        schemas::status()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        json!({ "stamp": self.stamp.nanos, "goal": pose2(self.goal), "pose_in_map": pose2(self.pose_in_map),
                "duty_left": self.duty_left, "duty_right": self.duty_right, "cycles": self.cycles,
                "overruns": self.overruns, "rejected_inputs": self.rejected_inputs,
                "pose_fixes_applied": self.pose_fixes_applied, "plan_id": self.plan_id,
                "path_index": self.path_index, "run_state": self.run_state, "has_goal": self.has_goal,
                "reason": self.reason, "stops": self.stops })
    }
}

impl Recordable for MotorDuties {
    fn schema_name() -> &'static str {
        "robot.MotorDuties"
    }
    fn schema() -> Value {
        schemas::motor()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        json!({ "stamp": self.stamp.nanos, "duty_left": self.duty_left, "duty_right": self.duty_right, "seq": self.seq })
    }
}

impl Recordable for EncoderCounts {
    fn schema_name() -> &'static str {
        "robot.EncoderCounts"
    }
    fn schema() -> Value {
        schemas::encoder()
    }
    fn log_time(&self) -> Stamp {
        self.stamp
    }
    fn to_json(&self) -> Value {
        json!({ "stamp": self.stamp.nanos, "left_pulses": self.left_pulses, "right_pulses": self.right_pulses })
    }
}
