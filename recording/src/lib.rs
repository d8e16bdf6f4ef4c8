//! Reading a recording (`robot record`'s MCAP file): its messages in file order, each with its
//! topic, and typed decoding whose errors name the file, the topic and the message. Messages are
//! JSON, or batches of rows in the recording's own binary `robot-columns` encoding ([`columns`]:
//! 1 kHz channels); [`Message::records`] reads either as rows. Shared by `robot trace`,
//! `perception replay` and the tests, which each pick the topics they need.
//!
//! A recording that ends without its summary (the recorder was killed) is read up to its last
//! complete chunk and reported with a warning; a file that is not MCAP, or is damaged before its
//! end, is an error naming the file and the place.
//!
//! ```no_run
//! # fn main() -> Result<(), recording::RecordingError> {
//! let file = recording::McapFile::open(std::path::Path::new("run.mcap"))?;
//! let mut stamps: Vec<u64> = Vec::new();
//! let read = file.for_each_message(|m| {
//!     if m.topic == "robot/pose_fix" {
//!         #[derive(serde::Deserialize)]
//!         struct Fix { scan_stamp: u64 }
//!         stamps.push(m.decode::<Fix>()?.scan_stamp);
//!     }
//!     Ok(())
//! })?;
//! # let _ = read; Ok(()) }
//! ```

pub mod columns;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be read.
    #[error("{}: cannot read: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's reason.
        reason: String,
    },
    /// The file does not start with the MCAP magic.
    #[error("{}: not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file is complete (it ends with the magic) but a record inside is damaged.
    #[error("{}: corrupt MCAP after message {after_messages}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Messages read before the damage.
        after_messages: u64,
        /// The reader's reason.
        reason: String,
    },
    /// A message does not have the fields of the type it is read as.
    #[error("{}: message {index} on `{topic}` (log time {log_time} ns): {reason}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its position among all messages, from 0.
        index: u64,
        /// Its log time.
        log_time: u64,
        /// serde_json's reason.
        reason: String,
    },
}

/// One message of a recording.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// Its channel's topic (`robot/scan`, …).
    pub topic: &'a str,
    /// Its position among all messages of the file, from 0.
    pub index: u64,
    /// Its log time (ns).
    pub log_time: u64,
    /// The payload (JSON, or `robot-columns` when [`Message::columns`] is set).
    pub data: &'a [u8],
    /// The channel's message encoding (`json`, `robot-columns`, …).
    pub encoding: &'a str,
    /// The column layout of a `robot-columns` message.
    pub columns: Option<&'a columns::Schema>,
    path: &'a Path,
}

impl Message<'_> {
    /// The payload as JSON of type `T`; an error names the file, topic, message and field.
    /// Floats parse back to the bits they were written from (serde_json `float_roundtrip`).
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, RecordingError> {
        if self.columns.is_some() {
            return Err(self.error(format!("a batch of rows ({}): read it with records()", self.encoding)));
        }
        serde_json::from_slice(self.data).map_err(|e| self.error(e.to_string()))
    }

    /// Every row of the message as `T`: each row of a `robot-columns` batch; each element of a
    /// JSON batch (`{"records": [...]}`, as `robot/timing` was written before the columns);
    /// otherwise the one JSON message.
    pub fn records<T: DeserializeOwned>(&self) -> Result<Vec<T>, RecordingError> {
        if let Some(schema) = self.columns {
            let rows = schema.decode(self.data).map_err(|e| self.error(e.0))?;
            return rows
                .into_iter()
                .enumerate()
                .map(|(i, row)| serde_json::from_value(serde_json::Value::Object(row)).map_err(|e| self.error(format!("row {i}: {e}"))))
                .collect();
        }
        let value: serde_json::Value = serde_json::from_slice(self.data).map_err(|e| self.error(e.to_string()))?;
        match value {
            serde_json::Value::Object(mut map) if map.get("records").is_some_and(|r| r.is_array()) => {
                let Some(serde_json::Value::Array(items)) = map.remove("records") else { return Ok(Vec::new()) };
                items.into_iter().enumerate().map(|(i, item)| serde_json::from_value(item).map_err(|e| self.error(format!("record {i}: {e}")))).collect()
            }
            other => Ok(vec![serde_json::from_value(other).map_err(|e| self.error(e.to_string()))?]),
        }
    }

    fn error(&self, reason: String) -> RecordingError {
        RecordingError::Message { path: self.path.to_path_buf(), topic: self.topic.to_string(), index: self.index, log_time: self.log_time, reason }
    }
}

/// What [`McapFile::for_each_message`] read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadSummary {
    /// Messages read, all topics.
    pub messages: u64,
    /// Set when the recording was cut short (read up to its last complete chunk).
    pub warning: Option<String>,
}

/// A recording read into memory.
#[derive(Debug, Clone)]
pub struct McapFile {
    path: PathBuf,
    bytes: Vec<u8>,
}

impl McapFile {
    /// Reads the file at `path` and checks that it is MCAP.
    pub fn open(path: &Path) -> Result<McapFile, RecordingError> {
        let bytes = std::fs::read(path).map_err(|e| RecordingError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordingError::NotMcap { path: path.to_path_buf() });
        }
        Ok(McapFile { path: path.to_path_buf(), bytes })
    }

    /// The file read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True when the file ends with the MCAP magic (the recorder finished it, summary included).
    pub fn is_complete(&self) -> bool {
        self.bytes.len() >= 2 * mcap::MAGIC.len() && self.bytes.ends_with(mcap::MAGIC)
    }

    fn corrupt(&self, after_messages: u64, reason: String) -> RecordingError {
        RecordingError::Corrupt { path: self.path.clone(), after_messages, reason }
    }

    /// Calls `each` for every message in file order (the official MCAP reader's message
    /// stream). Stops at the first error `each` returns. A cut-short file is read up to its last
    /// complete chunk and the summary says so; damage inside a complete file is an error.
    pub fn for_each_message(&self, mut each: impl FnMut(Message<'_>) -> Result<(), RecordingError>) -> Result<ReadSummary, RecordingError> {
        let stream = mcap::MessageStream::new(&self.bytes).map_err(|e| self.corrupt(0, e.to_string()))?;
        let complete = self.is_complete();
        let mut read = ReadSummary::default();
        let mut stream = std::panic::AssertUnwindSafe(stream);
        // The column layout of each robot-columns channel, parsed once (an error names the topic).
        let mut layouts: HashMap<u16, columns::Schema> = HashMap::new();
        loop {
            // mcap 0.26's chunk flattener sets no record length limit, so a damaged length near
            // 2^64 overflows an addition and panics inside the crate (found by this crate's
            // tests). Bad input must be an error naming the file: the panic is caught here and
            // the stream not used again.
            let next = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| stream.next()));
            let message = match next {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(_) => return Err(self.corrupt(read.messages, "a record's length runs past the end of the file (the MCAP reader gave up)".into())),
            };
            let message = match message {
                Ok(m) => m,
                Err(e) if complete => return Err(self.corrupt(read.messages, e.to_string())),
                Err(e) => {
                    // A killed recorder leaves its last chunk open; what came before is good.
                    read.warning = Some(format!(
                        "{}: the recording ends without its summary (interrupted?); read {} messages up to its last complete chunk, then: {e}",
                        self.path.display(),
                        read.messages
                    ));
                    break;
                }
            };
            let index = read.messages;
            read.messages += 1;
            let channel = &message.channel;
            if channel.message_encoding == columns::ENCODING && !layouts.contains_key(&channel.id) {
                let data = channel.schema.as_ref().map(|s| s.data.as_ref()).unwrap_or_default();
                let layout = columns::Schema::parse(data).map_err(|e| RecordingError::Message {
                    path: self.path.clone(),
                    topic: channel.topic.clone(),
                    index,
                    log_time: message.log_time,
                    reason: e.0,
                })?;
                layouts.insert(channel.id, layout);
            }
            let columns = layouts.get(&channel.id);
            each(Message { topic: &channel.topic, index, log_time: message.log_time, data: &message.data, encoding: &channel.message_encoding, columns, path: &self.path })?;
        }
        Ok(read)
    }

    /// The attachments (name, bytes), from the summary; none when the file has no summary (cut
    /// short). The recorder attaches the configs as `configs/<file>`.
    pub fn attachments(&self) -> Result<Vec<(String, Vec<u8>)>, RecordingError> {
        if !self.is_complete() {
            return Ok(Vec::new());
        }
        let bad = |e: mcap::McapError| self.corrupt(0, format!("attachments: {e}"));
        let Some(summary) = mcap::Summary::read(&self.bytes).map_err(bad)? else { return Ok(Vec::new()) };
        let mut out = Vec::new();
        for index in &summary.attachment_indexes {
            let a = mcap::read::attachment(&self.bytes, index).map_err(bad)?;
            out.push((a.name, a.data.into_owned()));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
