//! The MCAP file: the Foxglove SDK's MCAP writer as a sink of the session's [`Bus`], chunked and
//! zstd-compressed, with a `flush` that closes the current chunk so everything written so far
//! survives a crash (a half-written chunk after it is what a reader finds cut off).
//!
//! What the SDK writer does not do as our own did: it takes `publish_time` = `log_time` (the
//! message's own stamp) instead of the time the recorder received it, and it reports a failed
//! message write by a `tracing` warning rather than to the caller; a failing disk still surfaces
//! here within a second, as the error of the next [`McapFile::flush`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::{McapAttachment, McapCompression, McapWriteOptions, McapWriter, McapWriterHandle};
use shared_types::Stamp;

use super::bus::Bus;
use super::RecordError;

/// The writing end of one recording.
pub struct McapFile {
    handle: McapWriterHandle<BufWriter<File>>,
    path: PathBuf,
}

impl McapFile {
    /// Creates (truncates) `path` and attaches it to `bus`: from now on every message on the bus
    /// is written.
    pub fn create(path: &Path, bus: &Bus) -> Result<McapFile, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
        let options = McapWriteOptions::new()
            .compression(Some(McapCompression::Zstd))
            // zstd level 9 instead of the default 3: measured on the fast thesis run's chunks,
            // 4.80 → 4.53 MB, at about 40 MB/s where the recorder writes 0.15 MB/s (level 12:
            // 4.50 MB at a third of that speed).
            .compression_level(9)
            .profile("")
            .library(concat!("robot-recorder/", env!("CARGO_PKG_VERSION"), " (foxglove SDK)"))
            // Chunks close at the 1 s flush at the latest; this bounds them on busy seconds.
            .chunk_size(Some(1 << 20))
            // No per-chunk message index records (16 bytes a message, 5 % of the fast run's
            // file): they are optional (MCAP spec), readers find messages through the chunk
            // index in the summary or by reading the chunks, as a cut-short file is read anyway.
            .emit_message_indexes(false);
        let handle = McapWriter::with_options(options)
            .context(bus.context())
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, "cannot start the file", e))?;
        Ok(McapFile { handle, path: path.to_path_buf() })
    }

    /// Attaches a file (a config, the map) under `name`.
    pub fn attach(&self, name: &str, file: &Path) -> Result<(), RecordError> {
        let data = std::fs::read(file).map_err(|e| RecordError::Io { path: file.to_path_buf(), reason: format!("cannot read attachment: {e}") })?;
        let media_type = match file.extension().and_then(|e| e.to_str()) {
            Some("toml") => "application/toml",
            Some("yaml" | "yml") => "application/yaml",
            Some("pgm") => "image/x-portable-graymap",
            _ => "application/octet-stream",
        };
        let now = Stamp::now().nanos;
        let attachment = McapAttachment { log_time: now, create_time: now, name: name.to_string(), media_type: media_type.to_string(), data: data.into() };
        self.handle.attach(&attachment).map_err(|e| mcap_error(&self.path, name, e))
    }

    /// Writes a metadata record.
    pub fn metadata(&self, name: &str, entries: BTreeMap<String, String>) -> Result<(), RecordError> {
        self.handle.write_metadata(name, entries).map_err(|e| mcap_error(&self.path, name, e))
    }

    /// Closes the current chunk and flushes it to the file.
    pub fn flush(&self) -> Result<(), RecordError> {
        self.handle.flush().map_err(|e| mcap_error(&self.path, "flush", e))
    }

    /// Writes the summary and footer.
    pub fn finish(self) -> Result<(), RecordError> {
        let path = self.path;
        self.handle.close().map_err(|e| mcap_error(&path, "finish", e))?;
        Ok(())
    }
}

fn mcap_error(path: &Path, what: &str, e: foxglove::FoxgloveError) -> RecordError {
    RecordError::Mcap { path: path.to_path_buf(), what: what.to_string(), reason: e.to_string() }
}
