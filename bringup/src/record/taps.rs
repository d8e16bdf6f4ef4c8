//! One subscriber per channel, drained into the file. The list is checked against
//! `shared_types::channels::ALL` by a test, so a new channel cannot be left unrecorded.

use std::collections::BTreeMap;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{
    Command, EncoderCounts, MotorDuties, Odometry, PoseFix, Safety, ScanRecord, Status, TimedPath, TimingBatch, Truth,
};
use shared_types::Stamp;

use super::encode::{frame_transform, Recordable};
use super::schemas;
use super::bus::{Bus, TopicId};
use super::RecordError;

/// map → base transforms are written at most this often (odometry comes at 1 kHz; a viewer
/// interpolates between transforms).
const TF_EVERY_NS: u64 = 20_000_000;

trait Drain {
    fn drain(&mut self, sink: &mut Bus) -> Result<(), RecordError>;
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
}

impl<T: Recordable> Drain for Tap<T> {
    fn drain(&mut self, sink: &mut Bus) -> Result<(), RecordError> {
        let receive_error = |e: &dyn std::fmt::Debug| RecordError::Channel { channel: T::SPEC.name.into(), reason: format!("receive: {e:?}") };
        while let Some(sample) = self.subscriber.receive().map_err(|e| receive_error(&e))? {
            let payload = sample.payload();
            sink.write(self.topic_id, payload.log_time(), &payload.to_json())?;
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
    let topic_id = sink.add_topic(spec.name, T::schema_name(), &T::schema(), metadata)?;
    Ok(Box::new(Tap::<T> { subscriber, topic_id, tf: tf.map(|id| (id, Stamp::ZERO)), tf_count: 0, summary, count: 0 }))
}

impl Taps {
    /// Subscribes to every channel under `prefix` and registers its topic on `sink`; with
    /// `summaries`, also `robot/timing_summary` (a live viewer's plot figures, not recorded).
    pub fn open(prefix: &str, sink: &mut Bus, summaries: bool) -> Result<Taps, RecordError> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| RecordError::Channel { channel: "node".into(), reason: format!("{e:?}") })?;
        let tf_topic = sink.add_topic("tf", "foxglove.FrameTransform", &schemas::frame_transform(), BTreeMap::new())?;
        let summary = if summaries { Some(sink.add_topic("robot/timing_summary", "robot.TimingSummary", &schemas::timing_summary(), BTreeMap::new())?) } else { None };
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

    /// Messages written per channel topic, and the map → base transforms as `tf`.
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
        let taps = Taps::open(&prefix, &mut sink, false).unwrap();
        let mut recorded = taps.topics();
        let mut all: Vec<&str> = shared_types::channels::ALL.iter().map(|s| s.name).collect();
        recorded.sort_unstable();
        all.sort_unstable();
        assert_eq!(recorded, all);
    }
}
