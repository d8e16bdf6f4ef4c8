//! The MCAP file: chunked, zstd, JSON messages with JSON Schemas, and a `flush` that closes the
//! current chunk so everything written so far survives a crash (the MCAP writer finishes a chunk
//! before flushing; a half-written chunk after it is what a reader finds cut off).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use serde_json::Value;
use shared_types::Stamp;

use super::RecordError;

/// The writing end of one recording.
pub struct Sink {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    sequence: u32,
    messages: u64,
}

/// A topic registered in the file.
#[derive(Debug, Clone, Copy)]
pub struct TopicId(u16);

impl Sink {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> Result<Sink, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .library(concat!("robot-recorder/", env!("CARGO_PKG_VERSION")))
            // Chunks close at the 1 s flush at the latest; this bounds them on busy seconds.
            .chunk_size(Some(1 << 20));
        let writer = options.create(BufWriter::new(file)).map_err(|e| mcap_error(path, "cannot start the file", e))?;
        Ok(Sink { writer, path: path.to_path_buf(), sequence: 0, messages: 0 })
    }

    /// Registers `topic` with a JSON Schema named `schema_name`.
    pub fn add_topic(&mut self, topic: &str, schema_name: &str, schema: &Value, metadata: BTreeMap<String, String>) -> Result<TopicId, RecordError> {
        let data = serde_json::to_vec(schema).map_err(|e| RecordError::Encode { topic: topic.to_string(), reason: e.to_string() })?;
        let schema_id = self.writer.add_schema(schema_name, "jsonschema", &data).map_err(|e| mcap_error(&self.path, topic, e))?;
        let id = self.writer.add_channel(schema_id, topic, "json", &metadata).map_err(|e| mcap_error(&self.path, topic, e))?;
        Ok(TopicId(id))
    }

    /// Writes one message; `log_time` is its own stamp, `publish_time` when we received it.
    pub fn write(&mut self, topic: TopicId, log_time: Stamp, message: &Value) -> Result<(), RecordError> {
        let data = serde_json::to_vec(message).map_err(|e| RecordError::Encode { topic: format!("channel {}", topic.0), reason: e.to_string() })?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader { channel_id: topic.0, sequence: self.sequence, log_time: log_time.nanos, publish_time: Stamp::now().nanos };
        self.writer.write_to_known_channel(&header, &data).map_err(|e| mcap_error(&self.path, "message", e))?;
        self.messages += 1;
        Ok(())
    }

    /// Attaches a file (a config, the map) under `name`.
    pub fn attach(&mut self, name: &str, file: &Path) -> Result<(), RecordError> {
        let data = std::fs::read(file).map_err(|e| RecordError::Io { path: file.to_path_buf(), reason: format!("cannot read attachment: {e}") })?;
        let media_type = match file.extension().and_then(|e| e.to_str()) {
            Some("toml") => "application/toml",
            Some("yaml" | "yml") => "application/yaml",
            Some("pgm") => "image/x-portable-graymap",
            _ => "application/octet-stream",
        };
        let now = Stamp::now().nanos;
        let attachment = Attachment { log_time: now, create_time: now, name: name.to_string(), media_type: media_type.to_string(), data: data.into() };
        self.writer.attach(&attachment).map_err(|e| mcap_error(&self.path, name, e))
    }

    /// Writes a metadata record.
    pub fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<(), RecordError> {
        self.writer.write_metadata(&Metadata { name: name.to_string(), metadata: entries }).map_err(|e| mcap_error(&self.path, name, e))
    }

    /// Closes the current chunk and flushes it to the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(|e| mcap_error(&self.path, "flush", e))
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map_err(|e| mcap_error(&self.path, "finish", e))?;
        Ok(())
    }
}

fn mcap_error(path: &Path, what: &str, e: mcap::McapError) -> RecordError {
    RecordError::Mcap { path: path.to_path_buf(), what: what.to_string(), reason: e.to_string() }
}
