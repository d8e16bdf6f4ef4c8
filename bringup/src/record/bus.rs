//! The topics of a recording or a live session as Foxglove SDK channels in one
//! [`foxglove::Context`]. What reads them is a sink added to that context: the MCAP file
//! (`sink.rs`) or the live WebSocket server (`crate::foxglove`), so both carry the same topics
//! with the same schemas and encodings. A message logged while no sink wants its channel (a live
//! session nobody watches) costs one check and is dropped by the SDK.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, SinkId};
use serde_json::Value;
use shared_types::Stamp;

use super::RecordError;

/// A topic registered on the bus.
#[derive(Debug, Clone, Copy)]
pub struct TopicId(usize);

/// A latched message: its channel, its bytes and its log time.
type LatchedMessage = (Arc<RawChannel>, Vec<u8>, u64);

/// The last message of a latched topic per key: what a viewer that subscribes late is sent.
#[derive(Default)]
struct Latched {
    messages: HashMap<(ChannelId, String), LatchedMessage>,
}

/// The channels of one session and the context their sinks attach to.
pub struct Bus {
    context: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    latched: Arc<Mutex<Latched>>,
    messages: u64,
}

impl Default for Bus {
    fn default() -> Self {
        Bus::new()
    }
}

impl Bus {
    /// An empty bus with a context of its own (never the SDK's global one, so two sessions in
    /// one process never see each other's topics).
    pub fn new() -> Bus {
        Bus { context: Context::new(), channels: Vec::new(), latched: Arc::default(), messages: 0 }
    }

    /// The context sinks attach to.
    pub fn context(&self) -> &Arc<Context> {
        &self.context
    }

    /// Registers `topic` as JSON messages with the JSON Schema `schema` named `schema_name`.
    pub fn add_topic(&mut self, topic: &str, schema_name: &str, schema: &Value, metadata: BTreeMap<String, String>) -> Result<TopicId, RecordError> {
        let data = serde_json::to_vec(schema).map_err(|e| RecordError::Encode { topic: topic.to_string(), reason: e.to_string() })?;
        let channel = self
            .context
            .channel_builder(topic)
            .message_encoding("json")
            .schema(Schema::new(schema_name, "jsonschema", data))
            .metadata(metadata)
            .build_raw()
            .map_err(|e| RecordError::Channel { channel: topic.to_string(), reason: e.to_string() })?;
        self.channels.push(channel);
        Ok(TopicId(self.channels.len() - 1))
    }

    /// Registers `topic` as `robot-columns` batches (the `recording` crate's binary encoding,
    /// schema record = the column layout as JSON) named `schema_name`.
    pub fn add_columns_topic(&mut self, topic: &str, schema_name: &str, schema: &recording::columns::Schema, metadata: BTreeMap<String, String>) -> Result<TopicId, RecordError> {
        use recording::columns::ENCODING;
        let channel = self
            .context
            .channel_builder(topic)
            .message_encoding(ENCODING)
            .schema(Schema::new(schema_name, ENCODING, schema.to_json()))
            .metadata(metadata)
            .build_raw()
            .map_err(|e| RecordError::Channel { channel: topic.to_string(), reason: e.to_string() })?;
        self.channels.push(channel);
        Ok(TopicId(self.channels.len() - 1))
    }

    /// Registers `topic` as protobuf messages (`plot.rs`): schema `schema_name` with the
    /// serialized `FileDescriptorSet` `descriptor_set` as its data, as Foxglove expects.
    pub fn add_protobuf_topic(&mut self, topic: &str, schema_name: &str, descriptor_set: Vec<u8>, metadata: BTreeMap<String, String>) -> Result<TopicId, RecordError> {
        use super::plot::ENCODING;
        let channel = self
            .context
            .channel_builder(topic)
            .message_encoding(ENCODING)
            .schema(Schema::new(schema_name, ENCODING, descriptor_set))
            .metadata(metadata)
            .build_raw()
            .map_err(|e| RecordError::Channel { channel: topic.to_string(), reason: e.to_string() })?;
        self.channels.push(channel);
        Ok(TopicId(self.channels.len() - 1))
    }

    /// Writes one already encoded message (a column batch) stamped `log_time`.
    pub fn write_bytes(&mut self, topic: TopicId, log_time: Stamp, data: &[u8]) -> Result<(), RecordError> {
        self.channel(topic)?.log_with_meta(data, PartialMetadata::with_log_time(log_time.nanos));
        self.messages += 1;
        Ok(())
    }

    /// Writes one message stamped `log_time` (its own CLOCK_MONOTONIC stamp).
    pub fn write(&mut self, topic: TopicId, log_time: Stamp, message: &Value) -> Result<(), RecordError> {
        let channel = self.channel(topic)?;
        let data = serde_json::to_vec(message).map_err(|e| RecordError::Encode { topic: channel.topic().to_string(), reason: e.to_string() })?;
        channel.log_with_meta(&data, PartialMetadata::with_log_time(log_time.nanos));
        self.messages += 1;
        Ok(())
    }

    /// Writes one message and keeps it as the latest under `key` for viewers that subscribe later
    /// (the map, the static base → laser transform, the plan in force).
    pub fn write_latched(&mut self, topic: TopicId, key: &str, log_time: Stamp, message: &Value) -> Result<(), RecordError> {
        self.write(topic, log_time, message)?;
        let channel = self.channel(topic)?.clone();
        let data = serde_json::to_vec(message).map_err(|e| RecordError::Encode { topic: channel.topic().to_string(), reason: e.to_string() })?;
        if let Ok(mut latched) = self.latched.lock() {
            latched.messages.insert((channel.id(), key.to_string()), (channel, data, log_time.nanos));
        }
        Ok(())
    }

    /// A handle that replays the latched messages of one channel to one sink.
    pub fn latch(&self) -> Latch {
        Latch { latched: self.latched.clone() }
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn channel(&self, topic: TopicId) -> Result<&Arc<RawChannel>, RecordError> {
        self.channels.get(topic.0).ok_or_else(|| RecordError::Channel { channel: format!("topic #{}", topic.0), reason: "not registered".into() })
    }
}

/// Sends latched messages to a sink that just subscribed (shared with the server's listener).
#[derive(Clone)]
pub struct Latch {
    latched: Arc<Mutex<Latched>>,
}

impl Latch {
    /// Logs every latched message of `channel` to `sink` alone.
    pub fn replay(&self, channel: ChannelId, sink: SinkId) {
        let Ok(latched) = self.latched.lock() else { return };
        for ((id, _), (raw, data, log_time)) in &latched.messages {
            if *id == channel {
                raw.log_with_meta_to_sink(data, PartialMetadata::with_log_time(*log_time), Some(sink));
            }
        }
    }
}
