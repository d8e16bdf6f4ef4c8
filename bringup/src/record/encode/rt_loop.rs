//! What rt-loop publishes (odometry, timing, status) and the operator's commands, as recorded.

use recording::columns::{Cell, Column, Kind, Schema};
use serde_json::{json, Value};
use shared_types::channels::{Command, Odometry, Status, TimingBatch};
use shared_types::{Pose2, Stamp};

use super::super::plot::Plot;
use super::super::schemas;
use super::{pose2, pose_in_frame, schema, Recordable, PLOT_EVERY_NS};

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
