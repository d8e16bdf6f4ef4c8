//! What perception publishes (pose fixes, scans, paths, safety verdicts), as recorded.

use recording::columns::{Cell, Column, Kind, Schema};
use serde_json::{json, Value};
use shared_types::channels::{PoseFix, Safety, ScanRecord, TimedPath};
use shared_types::{Pose2, Stamp};

use super::super::schemas;
use super::{fox_pose, fox_time, pose2, pose_in_frame, schema, Recordable};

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
            "rms_m": self.rms_m, "inlier_ratio": self.inlier_ratio, "seq": self.seq, "degenerate": self.degenerate, "reset": self.reset }))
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
        // but keeps the beam's index; the raw codes stay in `range_codes` ([beam, code] pairs),
        // so the raw ranges are `ranges` × 1000 (exact: the metres are mm × 0.001 printed to
        // round-trip) with the codes put back (`perception replay` reads them so).
        let ranges: Vec<f64> = ranges_mm.iter().map(|&mm| if mm < 20 { 0.0 } else { f64::from(mm) * 1e-3 }).collect();
        let codes: Vec<[u16; 2]> = ranges_mm.iter().enumerate().filter(|(_, &mm)| mm < 20).map(|(i, &mm)| [i as u16, mm]).collect();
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
            "rms_m": self.rms_m, "localized": self.localized, "range_codes": codes,
            "points": self.points_len, "obstacles": self.obstacles_len,
        })
    }
    /// `robot/scan_points`: the filtered points (`obstacle` false) and the obstacle points of
    /// each scan, to the millimetre (derived data, for viewing and checking: `perception replay`
    /// recomputes them exactly from the ranges); the message's log time is the scan's stamp.
    fn side_columns() -> Option<(&'static str, Schema)> {
        Some(("robot/scan_points", schema(vec![
            Column::new("x_mm", Kind::I64, "in map, mm (rounded)"),
            Column::new("y_mm", Kind::I64, "in map, mm (rounded)"),
            Column::new("obstacle", Kind::Bool, "an obstacle point (not in the map), else a filtered point used for matching"),
        ])))
    }
    fn side_rows(&self, out: &mut Vec<Vec<Cell>>) {
        let points = &self.points[..(self.points_len as usize).min(self.points.len())];
        let obstacles = &self.obstacles[..(self.obstacles_len as usize).min(self.obstacles.len())];
        let mm = |v: f32| (f64::from(v) * 1000.0).round() as i64;
        for (list, obstacle) in [(points, false), (obstacles, true)] {
            out.extend(list.iter().map(|p| vec![Cell::I64(mm(p[0])), Cell::I64(mm(p[1])), Cell::Bool(obstacle)]));
        }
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
