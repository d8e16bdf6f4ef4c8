//! The pure SCIP 2.0 codec (scip2.md): request encoding, reply parsing, checksums, character
//! encodings, status codes, scan assembly. No I/O: bytes in, values out. Both the driver
//! (`perception::lidar`) and the emulator (`sim::emulator`) use it, so the protocol is written once
//! (design.md).

pub mod encoding;
pub mod info;
pub mod line;
pub mod request;
pub mod scan;
pub mod status;
pub mod stream;

pub use encoding::{checksum, checksum_ok, decode, encode, encode_into, DecodeError, Encoding};
pub use info::{InfoError, SensorParams, VersionInfo};
pub use line::{Line, LineReader, MAX_LINE};
pub use request::{Parsed, Request, RequestError, StepRange, TimeControl};
pub use scan::{write_data_lines, write_scan_reply, write_timestamp_line, ScanDecoder, ScanError, LINE_PAYLOAD, MAX_VALUES};
pub use status::{Status, StatusError};
pub use stream::{DropReason, Event, Reply, ReplyAssembler, Scan};

/// Steps of the URG-04LX (0…768).
pub const URG_STEPS: usize = 769;
/// The 24-bit timestamp wraps at 2^24 ms (scip2.md §2).
pub const TIMESTAMP_MODULUS: u32 = 1 << 24;

/// Feeds `bytes` through a line reader and an assembler, calling `on_event` for each event.
/// A convenience for tests and tools; the driver runs the same two steps itself.
pub fn feed(reader: &mut LineReader, assembler: &mut ReplyAssembler, bytes: &[u8], mut on_event: impl FnMut(Event<'_>)) {
    for &b in bytes {
        if let Some(line) = reader.push(b) {
            if let Some(event) = assembler.push(line) {
                on_event(event);
            }
        }
    }
}
