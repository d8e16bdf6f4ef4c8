//! Each channel payload as the JSON message the recording holds (schemas in `schemas.rs`). Field
//! names are the payload's own, so the recording reads like the Rust types; stamps stay integer
//! nanoseconds on CLOCK_MONOTONIC so that no timing is rounded away.

use recording::columns::{Cell, Column, Kind, Schema};
use serde_json::{json, Value};
use shared_types::channels::{
    Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, ScanRecord, Status, TimedPath, TimingBatch, Truth,
};
use shared_types::{Channel, Pose2, Stamp};

use super::plot::Plot;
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
    /// The column layout when the channel is recorded as `robot-columns` batches (1 kHz
    /// channels) instead of one JSON message per sample.
    fn columns() -> Option<Schema> {
        None
    }
    /// The message's rows, in [`Recordable::columns`] order (a timing batch has many).
    fn rows(&self, _out: &mut Vec<Vec<Cell>>) {}
    /// A viewer's JSON topic beside the column batches (its name, and how often it is written,
    /// ns): Foxglove draws poses only from JSON or protobuf messages of its own schemas.
    fn view() -> Option<(&'static str, u64)> {
        None
    }
    /// A second topic of column batches, one message per sample (the scan's points: many per
    /// scan, and cheaper as columns than as JSON).
    fn side_columns() -> Option<(&'static str, Schema)> {
        None
    }
    /// The side topic's rows of this sample.
    fn side_rows(&self, _out: &mut Vec<Vec<Cell>>) {}
    /// A column channel's plottable twin (protobuf, decimated; see `plot.rs`).
    fn plot() -> Option<Plot> {
        None
    }
    /// For a latest-value JSON channel written at 100 Hz: whether this sample is worth writing
    /// after `last` (the last one written); the others are left out of the recording.
    fn worth_writing(&self, _last: &Self) -> bool {
        true
    }
}

/// Columns of a 1 kHz pose-like channel; `f32` where noted: single precision keeps 1 µm at
/// 10 m and 0.3 µrad, far below what the sensors resolve, at a third of the file size.
/// How often the plottable twins of the 1 kHz channels keep a sample (ns): 20 Hz, like `tf`;
/// what fits the 5 MB budget of the fast thesis run (measured: at 50 Hz the run was 5.28 MB,
/// see `plot.rs`).
pub const PLOT_EVERY_NS: u64 = 50_000_000;

fn f32c(v: f64) -> Cell {
    Cell::F32(v as f32)
}

fn schema(columns: Vec<Column>) -> Schema {
    // The column lists below are fixed, so a bad `delta_from` is a programming error caught by
    // the unit test `column_schemas_are_valid`; never a panic here.
    Schema::new(columns.clone()).unwrap_or(Schema { encoding: recording::columns::RULE.into(), columns })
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
    fn columns() -> Option<Schema> {
        let f = |name: &str, what: &str| Column::new(name, Kind::F32, &format!("{what} (f32)"));
        Some(schema(vec![
            Column::new("stamp", Kind::U64, "when the model pose was valid (CLOCK_MONOTONIC ns)"),
            f("x", "model pose of base in map, m"),
            f("y", "model pose of base in map, m"),
            f("theta", "model heading, rad"),
            f("v", "commanded forward speed, m/s"),
            f("omega", "commanded yaw rate, rad/s"),
            Column::new("seq", Kind::U64, "rt-loop cycle counter"),
            Column::new("run_state", Kind::U64, "RunState as u8"),
        ]))
    }
    fn view() -> Option<(&'static str, u64)> {
        Some(("robot/odometry_pose", 100_000_000))
    }
    fn plot() -> Option<Plot> {
        Some(Plot { topic: "robot/odometry_plot", message: "OdometryPlot", every_ns: PLOT_EVERY_NS, fields: &["x", "y", "theta", "v", "omega", "run_state"] })
    }
    fn rows(&self, out: &mut Vec<Vec<Cell>>) {
        let p = self.pose_in_map;
        out.push(vec![
            Cell::U64(self.stamp.nanos), Cell::F32(p.x as f32), Cell::F32(p.y as f32), Cell::F32(p.theta as f32),
            Cell::F32(self.v as f32), Cell::F32(self.omega as f32), Cell::U64(self.seq), Cell::U64(u64::from(self.run_state)),
        ]);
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
            "rms_m": self.rms_m, "inlier_ratio": self.inlier_ratio, "seq": self.seq, "degenerate": self.degenerate, "reset": self.reset }))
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
    fn columns() -> Option<Schema> {
        let f = |name: &str, what: &str| Column::new(name, Kind::F32, &format!("{what} (f32)"));
        Some(schema(vec![
            Column::new("stamp", Kind::U64, "host time of this state (CLOCK_MONOTONIC ns)"),
            f("x", "true pose of base in map, m"), f("y", "m"), f("theta", "rad"),
            f("v", "m/s"), f("omega", "rad/s"), f("clearance_m", "m"), f("min_clearance_m", "m"),
            Column::new("collisions", Kind::U64, "contacts since start"),
            Column::new("last_collision_stamp", Kind::U64, "last contact began (CLOCK_MONOTONIC ns)"),
            f("last_collision_x", "where, m"), f("last_collision_y", "m"), f("last_collision_theta", "rad"),
            Column::new("scenario_time_s", Kind::F64, "s"), f("duty_left", "0…1"), f("duty_right", "0…1"),
        ]))
    }
    fn rows(&self, out: &mut Vec<Vec<Cell>>) {
        let (p, c) = (self.pose_in_map, self.last_collision_pose);
        out.push(vec![
            Cell::U64(self.stamp.nanos), f32c(p.x), f32c(p.y), f32c(p.theta), f32c(self.v), f32c(self.omega),
            f32c(self.clearance_m), f32c(self.min_clearance_m), Cell::U64(u64::from(self.collisions)),
            Cell::U64(self.last_collision_stamp.nanos), f32c(c.x), f32c(c.y), f32c(c.theta),
            Cell::F64(self.scenario_time_s), f32c(self.duty_left), f32c(self.duty_right),
        ]);
    }
    fn plot() -> Option<Plot> {
        Some(Plot { topic: "sim/truth_plot", message: "TruthPlot", every_ns: PLOT_EVERY_NS, fields: &["x", "y", "theta", "v", "omega", "clearance_m", "min_clearance_m", "collisions"] })
    }
    fn view() -> Option<(&'static str, u64)> {
        Some(("sim/truth_pose", 50_000_000))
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
    fn columns() -> Option<Schema> {
        let ns = |name: &str, base: &str, what: &str| Column::from(name, Kind::U64, base, &format!("{what} (CLOCK_MONOTONIC ns)"));
        Some(schema(vec![
            Column::new("deadline", Kind::U64, "the absolute deadline slept until (CLOCK_MONOTONIC ns)"),
            ns("wake", "deadline", "woke"),
            ns("compute_end", "wake", "read → update → write finished"),
            Column::new("pose_fix_scan_stamp", Kind::U64, "scan stamp of the newest pose fix known (0: none)"),
            Column::new("pose_fix_publish_stamp", Kind::U64, "publish stamp of that fix"),
            Column::new("safety_scan_stamp", Kind::U64, "scan stamp of the newest safety heartbeat"),
            Column::new("cycle", Kind::U64, "cycle counter"),
            Column::new("applied_pose_fix_seq", Kind::U64, "pose fix applied in this cycle (0: none)"),
            Column::step_of("step_ns", Kind::U64, "wake", "time the cycle advanced the model by, ns (usually the gap since the previous wake)"),
            Column::new("flags", Kind::U64, "CycleRecord flags: 1 LONG_STEP, 2 STEP_BOUNDED"),
        ]))
    }
    fn rows(&self, out: &mut Vec<Vec<Cell>>) {
        for r in self.valid_records() {
            out.push(vec![
                Cell::U64(r.deadline.nanos), Cell::U64(r.wake.nanos), Cell::U64(r.compute_end.nanos),
                Cell::U64(r.pose_fix_scan_stamp.nanos), Cell::U64(r.pose_fix_publish_stamp.nanos), Cell::U64(r.safety_scan_stamp.nanos),
                Cell::U64(r.cycle), Cell::U64(r.applied_pose_fix_seq), Cell::U64(r.step_ns), Cell::U64(u64::from(r.flags)),
            ]);
        }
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
            "compute_max_us": max(&compute), "pose_fix_age_ms": fix_age_ms,
            "long_steps": records.iter().filter(|r| r.flags & shared_types::channels::timing::flags::LONG_STEP != 0).count() }))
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
    /// Every change of state, reason, goal, plan, stops or counters of trouble; else every
    /// 100 ms (the pose and duties are in odometry and sim/motor at 1 kHz; cycles count on).
    fn worth_writing(&self, last: &Self) -> bool {
        let key = |s: &Status| (s.run_state, s.reason, s.has_goal, s.plan_id, s.stops, s.overruns, s.rejected_inputs, s.goal.x.to_bits(), s.goal.y.to_bits(), s.goal.theta.to_bits());
        key(self) != key(last) || self.stamp.nanos >= last.stamp.nanos.saturating_add(100_000_000)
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
    fn columns() -> Option<Schema> {
        Some(schema(vec![
            Column::new("stamp", Kind::U64, "written (CLOCK_MONOTONIC ns)"),
            Column::new("duty_left", Kind::F32, "0…1, 0.5 neutral (f32: finer than any PWM period)"),
            Column::new("duty_right", Kind::F32, "0…1, 0.5 neutral (f32)"),
            Column::new("seq", Kind::U64, "writer's cycle"),
        ]))
    }
    fn rows(&self, out: &mut Vec<Vec<Cell>>) {
        out.push(vec![Cell::U64(self.stamp.nanos), Cell::F32(self.duty_left as f32), Cell::F32(self.duty_right as f32), Cell::U64(self.seq)]);
    }
    fn plot() -> Option<Plot> {
        Some(Plot { topic: "sim/motor_plot", message: "MotorPlot", every_ns: PLOT_EVERY_NS, fields: &["duty_left", "duty_right"] })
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
    fn columns() -> Option<Schema> {
        Some(schema(vec![
            Column::new("stamp", Kind::U64, "read (CLOCK_MONOTONIC ns)"),
            Column::new("left_pulses", Kind::I64, "cumulative pulses"),
            Column::new("right_pulses", Kind::I64, "cumulative pulses"),
        ]))
    }
    fn rows(&self, out: &mut Vec<Vec<Cell>>) {
        out.push(vec![Cell::U64(self.stamp.nanos), Cell::I64(self.left_pulses), Cell::I64(self.right_pulses)]);
    }    fn plot() -> Option<Plot> {
        Some(Plot { topic: "sim/encoder_plot", message: "EncoderPlot", every_ns: PLOT_EVERY_NS, fields: &["left_pulses", "right_pulses"] })
    }
}

#[cfg(test)]
mod column_tests {
    use super::*;

    #[test]
    fn plots_resolve_against_their_columns() {
        let plots = [(Odometry::plot(), Odometry::columns()), (MotorDuties::plot(), MotorDuties::columns()), (EncoderCounts::plot(), EncoderCounts::columns()), (Truth::plot(), Truth::columns())];
        for (plot, columns) in plots {
            let resolved = plot.unwrap().resolve(&columns.unwrap()).unwrap();
            assert!(!resolved.descriptor_set().is_empty());
        }
    }

    #[test]
    fn column_schemas_are_valid() {
        for schema in [Odometry::columns(), TimingBatch::columns(), MotorDuties::columns(), EncoderCounts::columns(), Truth::columns(), ScanRecord::side_columns().map(|s| s.1)] {
            let schema = schema.unwrap();
            Schema::new(schema.columns.clone()).unwrap();
        }
    }
}
