//! One subscriber per channel, drained into the file. The list is checked against
//! `shared_types::channels::ALL` by a test, so a new channel cannot be left unrecorded.
//!
//! Channels with a column layout (the 1 kHz ones and rt-loop's cycle records) are written as
//! `robot-columns` batches of [`ROWS_PER_BATCH`] rows (one message per 100 ms instead of 100),
//! the rest as one JSON message per sample (`robot/status` only when it changes or every 100 ms).
//! Odometry and the truth also get a viewer's topic, `robot/odometry_pose` (10 Hz) and
//! `sim/truth_pose` (20 Hz), `foxglove.PoseInFrame` JSON as before, as `tf` has map → base, and
//! the 1 kHz channels a decimated protobuf twin Foxglove can plot (`plot.rs`).

use std::collections::BTreeMap;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{
    Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, ScanRecord, Status, TimedPath, TimingBatch, Truth,
};
use shared_types::Stamp;

use recording::columns::Cell;

use super::encode::{frame_transform, Recordable};
use super::plot::Resolved;
use super::schemas;
use super::bus::{Bus, TopicId};
use super::RecordError;

/// map → base transforms are written at most this often (odometry comes at 1 kHz; a viewer
/// interpolates between transforms).
const TF_EVERY_NS: u64 = 50_000_000;
/// Rows per `robot-columns` message.
pub const ROWS_PER_BATCH: usize = 100;

trait Drain {
    fn drain(&mut self, sink: &mut Bus) -> Result<(), RecordError>;
    /// Writes the rows waiting for a full batch (at each file flush and at the end).
    fn flush(&mut self, sink: &mut Bus) -> Result<(), RecordError>;
    fn topic(&self) -> &'static str;
    fn count(&self) -> u64;
    fn tf_count(&self) -> u64;
}

struct Tap<T: Recordable> {
    subscriber: Subscriber<ipc::Service, T, ()>,
    topic_id: TopicId,
    tf: Option<(TopicId, Stamp)>,
    tf_count: u64,
    summary: Option<TopicId>,
    count: u64,
    /// The viewer's topic, how often it is written (ns) and the stamp last written to it.
    view: Option<(TopicId, u64, Stamp)>,
    /// The side topic of column batches (one message per sample).
    side: Option<TopicId>,
    /// The last sample written (JSON channels that skip samples not worth writing).
    last: Option<T>,
    /// The plottable twin (column channels): its topic, layout, the stamp last written, a buffer.
    plot: Option<(TopicId, Resolved, Stamp, Vec<u8>)>,
    /// Rows not written yet (column channels) and the newest row's log time.
    pending: Vec<Vec<Cell>>,
    pending_log_time: Stamp,
}

impl<T: Recordable> Drain for Tap<T> {
    fn drain(&mut self, sink: &mut Bus) -> Result<(), RecordError> {
        let receive_error = |e: &dyn std::fmt::Debug| RecordError::Channel { channel: T::SPEC.name.into(), reason: format!("receive: {e:?}") };
        while let Some(sample) = self.subscriber.receive().map_err(|e| receive_error(&e))? {
            let payload = sample.payload();
            if T::columns().is_some() {
                let first_new = self.pending.len();
                payload.rows(&mut self.pending);
                self.pending_log_time = payload.log_time();
                if let (Some((plot_id, resolved, last, buf)), Some(row)) = (&mut self.plot, self.pending.get(first_new)) {
                    let stamp = payload.log_time();
                    if stamp.nanos >= last.nanos.saturating_add(resolved.plot().every_ns) || last.is_zero() {
                        resolved.encode(row, buf).map_err(|e| RecordError::Encode { topic: e.topic.into(), reason: e.reason })?;
                        sink.write_bytes(*plot_id, stamp, buf)?;
                        *last = stamp;
                    }
                }
                if self.pending.len() >= ROWS_PER_BATCH {
                    self.flush(sink)?;
                }
            } else if self.last.is_none_or(|last| payload.worth_writing(&last)) {
                sink.write(self.topic_id, payload.log_time(), &payload.to_json())?;
                self.last = Some(*payload);
            }
            if let (Some(side), Some((name, schema))) = (self.side, T::side_columns()) {
                let mut rows = Vec::new();
                payload.side_rows(&mut rows);
                let data = schema.encode(&rows).map_err(|e| RecordError::Encode { topic: name.into(), reason: e.0 })?;
                sink.write_bytes(side, payload.log_time(), &data)?;
            }
            if let Some((view_id, every, last)) = &mut self.view {
                let stamp = payload.log_time();
                if stamp.nanos >= last.nanos.saturating_add(*every) || last.is_zero() {
                    sink.write(*view_id, stamp, &view_json(payload.to_json()))?;
                    *last = stamp;
                }
            }
            self.count += 1;
            if let Some(summary) = self.summary.and_then(|id| payload.summary().map(|s| (id, s))) {
                sink.write(summary.0, payload.log_time(), &summary.1)?;
            }
            if let (Some((tf_id, last)), Some((stamp, pose))) = (&mut self.tf, payload.map_from_base()) {
                if stamp.nanos >= last.nanos.saturating_add(TF_EVERY_NS) || last.is_zero() {
                    sink.write(*tf_id, stamp, &frame_transform(stamp, "map", "base", pose))?;
                    *last = stamp;
                    self.tf_count += 1;
                }
            }
        }
        Ok(())
    }
    fn flush(&mut self, sink: &mut Bus) -> Result<(), RecordError> {
        let Some(schema) = T::columns() else { return Ok(()) };
        if self.pending.is_empty() {
            return Ok(());
        }
        let data = schema.encode(&self.pending).map_err(|e| RecordError::Encode { topic: T::SPEC.name.into(), reason: e.0 })?;
        // The batch exists once its newest row does.
        sink.write_bytes(self.topic_id, self.pending_log_time, &data)?;
        self.pending.clear();
        Ok(())
    }
    fn topic(&self) -> &'static str {
        T::SPEC.name
    }
    fn count(&self) -> u64 {
        self.count
    }
    fn tf_count(&self) -> u64 {
        self.tf_count
    }
}

/// A viewer's pose message: the `foxglove.PoseInFrame` fields and the sample's stamp, nothing
/// else (the full rows are in the column batches).
fn view_json(mut full: serde_json::Value) -> serde_json::Value {
    if let serde_json::Value::Object(map) = &mut full {
        map.retain(|k, _| matches!(k.as_str(), "timestamp" | "frame_id" | "pose" | "stamp" | "seq"));
    }
    full
}

/// Every channel's subscriber.
pub struct Taps {
    taps: Vec<Box<dyn Drain>>,
    // Subscribers borrow nothing from the node, but the node must outlive them.
    _node: Node<ipc::Service>,
}

fn tap<T: Recordable>(node: &Node<ipc::Service>, prefix: &str, sink: &mut Bus, tf: Option<TopicId>, summary: Option<TopicId>) -> Result<Box<dyn Drain>, RecordError> {
    let spec = T::SPEC;
    let channel_error = |reason: String| RecordError::Channel { channel: spec.name.into(), reason };
    let service = open::<ipc::Service, T>(node, prefix).map_err(|e| channel_error(e.to_string()))?;
    let subscriber = service.subscriber_builder().create().map_err(|e| channel_error(format!("cannot subscribe: {e:?}")))?;
    let metadata = BTreeMap::from([
        ("service".to_string(), spec.service_name(prefix)),
        ("rate_hz".to_string(), spec.rate_hz.to_string()),
        ("subscriber_buffer".to_string(), spec.subscriber_buffer.to_string()),
    ]);
    let (topic_id, view, plot) = match T::columns() {
        Some(columns) => {
            let view = match T::view() {
                Some((name, every)) => {
                    let schema = schemas::pose_in_frame(&format!("{} at most every {} ms, for viewers (all samples: {})", spec.name, every / 1_000_000, spec.name), vec![
                        ("stamp", serde_json::json!({ "type": "integer", "description": "the sample's stamp (CLOCK_MONOTONIC ns)" })),
                        ("seq", serde_json::json!({ "type": "integer", "description": "rt-loop's cycle (odometry only)" })),
                    ]);
                    Some((sink.add_topic(name, "foxglove.PoseInFrame", &schema, BTreeMap::new())?, every, Stamp::ZERO))
                }
                None => None,
            };
            let name = format!("robot.{}Columns", T::schema_name().trim_start_matches("robot.").trim_start_matches("foxglove."));
            let plot = match T::plot() {
                Some(plot) => {
                    let resolved = plot.resolve(&columns).map_err(|e| RecordError::Encode { topic: e.topic.into(), reason: e.reason })?;
                    let meta = BTreeMap::from([
                        ("source".to_string(), spec.name.to_string()),
                        ("plot_every_ms".to_string(), (plot.every_ns / 1_000_000).to_string()),
                    ]);
                    let id = sink.add_protobuf_topic(plot.topic, &plot.schema_name(), resolved.descriptor_set(), meta)?;
                    Some((id, resolved, Stamp::ZERO, Vec::with_capacity(64)))
                }
                None => None,
            };
            (sink.add_columns_topic(spec.name, &name, &columns, metadata)?, view, plot)
        }
        None => (sink.add_topic(spec.name, T::schema_name(), &T::schema(), metadata)?, None, None),
    };
    let side = match T::side_columns() {
        Some((name, schema)) => Some(sink.add_columns_topic(name, &format!("robot.{}Columns", name.rsplit('/').next().unwrap_or(name)), &schema, BTreeMap::new())?),
        None => None,
    };
    let pending = Vec::with_capacity(ROWS_PER_BATCH + shared_types::channels::TIMING_BATCH);
    Ok(Box::new(Tap::<T> { subscriber, topic_id, tf: tf.map(|id| (id, Stamp::ZERO)), tf_count: 0, summary, count: 0, view, side, plot, last: None, pending, pending_log_time: Stamp::ZERO }))
}

impl Taps {
    /// Subscribes to every channel under `prefix` and registers its topic on `sink`, with
    /// `robot/timing_summary` (per timing batch a few plottable figures: how Foxglove plots the
    /// cycle timing, live and from a file; the full records are `robot/timing`).
    pub fn open(prefix: &str, sink: &mut Bus) -> Result<Taps, RecordError> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| RecordError::Channel { channel: "node".into(), reason: format!("{e:?}") })?;
        let tf_topic = sink.add_topic("tf", "foxglove.FrameTransform", &schemas::frame_transform(), BTreeMap::new())?;
        let summary = Some(sink.add_topic("robot/timing_summary", "robot.TimingSummary", &schemas::timing_summary(), BTreeMap::new())?);
        let taps = vec![
            tap::<Odometry>(&node, prefix, sink, Some(tf_topic), None)?,
            tap::<PoseFix>(&node, prefix, sink, None, None)?,
            tap::<TimedPath>(&node, prefix, sink, None, None)?,
            tap::<Safety>(&node, prefix, sink, None, None)?,
            tap::<Command>(&node, prefix, sink, None, None)?,
            tap::<Status>(&node, prefix, sink, None, None)?,
            tap::<TimingBatch>(&node, prefix, sink, None, summary)?,
            tap::<ScanRecord>(&node, prefix, sink, None, None)?,
            tap::<MotorDuties>(&node, prefix, sink, None, None)?,
            tap::<EncoderCounts>(&node, prefix, sink, None, None)?,
            tap::<Truth>(&node, prefix, sink, None, None)?,
        ];
        Ok(Taps { taps, _node: node })
    }

    /// Writes every sample waiting on every channel.
    pub fn drain(&mut self, sink: &mut Bus) -> Result<(), RecordError> {
        for tap in &mut self.taps {
            tap.drain(sink)?;
        }
        Ok(())
    }

    /// Writes every partial column batch (what a crash could otherwise lose beyond the flush).
    pub fn flush(&mut self, sink: &mut Bus) -> Result<(), RecordError> {
        for tap in &mut self.taps {
            tap.flush(sink)?;
        }
        Ok(())
    }

    /// Samples recorded per channel topic, and the map → base transforms as `tf`.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        let mut counts: BTreeMap<String, u64> = self.taps.iter().map(|t| (t.topic().to_string(), t.count())).collect();
        counts.insert("tf".into(), self.taps.iter().map(|t| t.tf_count()).sum());
        counts
    }

    /// The channel names recorded.
    #[cfg(test)]
    pub fn topics(&self) -> Vec<&'static str> {
        self.taps.iter().map(|t| t.topic()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_is_recorded() {
        let mut sink = Bus::new();
        let prefix = format!("rec-unit-{}-{}", std::process::id(), Stamp::now().nanos);
        let taps = Taps::open(&prefix, &mut sink).unwrap();
        let mut recorded = taps.topics();
        let mut all: Vec<&str> = shared_types::channels::ALL.iter().map(|s| s.name).collect();
        recorded.sort_unstable();
        all.sort_unstable();
        assert_eq!(recorded, all);
    }
}
