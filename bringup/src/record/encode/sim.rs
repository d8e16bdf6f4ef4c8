//! What the simulator publishes (the true pose, the motors' duties, the encoders), as recorded.

use recording::columns::{Cell, Column, Kind, Schema};
use serde_json::{json, Value};
use shared_types::channels::{EncoderCounts, MotorDuties, Truth};
use shared_types::Stamp;

use super::super::plot::Plot;
use super::super::schemas;
use super::{f32c, pose2, pose_in_frame, schema, Recordable, PLOT_EVERY_NS};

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
    }
    fn plot() -> Option<Plot> {
        Some(Plot { topic: "sim/encoder_plot", message: "EncoderPlot", every_ns: PLOT_EVERY_NS, fields: &["left_pulses", "right_pulses"] })
    }
}
