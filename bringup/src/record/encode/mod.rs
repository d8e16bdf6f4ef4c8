//! Each channel payload as the JSON message the recording holds (schemas in `schemas.rs`). Field
//! names are the payload's own, so the recording reads like the Rust types; stamps stay integer
//! nanoseconds on CLOCK_MONOTONIC so that no timing is rounded away.

use recording::columns::{Cell, Column, Schema};
use serde_json::{json, Value};
use shared_types::{Channel, Pose2, Stamp};

use super::plot::Plot;

mod perception;
mod rt_loop;
mod sim;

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

/// How often the plottable twins of the 1 kHz channels keep a sample (ns): 20 Hz, like `tf`;
/// what fits the 5 MB budget of the fast thesis run (measured: at 50 Hz the run was 5.28 MB,
/// see `plot.rs`).
pub const PLOT_EVERY_NS: u64 = 50_000_000;

/// A cell in single precision: it keeps 1 µm at 10 m and 0.3 µrad, far below what the sensors
/// resolve, at a third of the file size of the 1 kHz pose-like channels.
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

#[cfg(test)]
mod column_tests {
    use super::*;
    use shared_types::channels::{EncoderCounts, MotorDuties, Odometry, ScanRecord, TimingBatch, Truth};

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
