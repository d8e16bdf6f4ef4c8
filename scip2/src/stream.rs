//! Reply assembly: lines in, whole replies and scans out. Resyncs on the next echo after any
//! garbage, partial or corrupt reply (scip2.md §1, §3 MD/MS sequence, §5 hokuyo_node's
//! "skip lines until the expected echo"). Never panics; memory is bounded.

use crate::encoding::{checksum_ok, decode, Encoding};
use crate::line::{Line, MAX_LINE};
use crate::request::Request;
use crate::scan::{ScanDecoder, ScanError};
use crate::status::{Status, StatusError};

/// Most body lines of a text reply (VV has 5, PP 8, II 7).
pub const MAX_TEXT_LINES: usize = 16;

/// A complete reply that is not scan data (acknowledges, VV/PP/II, TM1, errors).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Reply {
    /// The echo line as received.
    pub echo: Vec<u8>,
    /// The echo parsed as a request (None when the echo is not a valid request).
    pub request: Option<Request>,
    /// The status (None only in [`Reply::default`]).
    pub status: Option<Status>,
    /// Body lines (each with its sum), without the final empty line.
    pub body: Vec<Vec<u8>>,
}

impl Reply {
    /// The two command letters of the echo (`??` when shorter).
    pub fn command(&self) -> [u8; 2] {
        match self.echo.as_slice() {
            [a, b, ..] => [*a, *b],
            _ => *b"??",
        }
    }
}

/// A decoded scan (MD/MS with status 99, GD/GS with status 00).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scan<'a> {
    /// The echo parsed; for MD/MS `scans` holds the remaining-scan count.
    pub request: Request,
    /// The sensor's 24-bit ms timestamp (at step 0).
    pub timestamp_ms: u32,
    /// The values, in step order.
    pub values: &'a [u32],
}

/// Why a reply was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DropReason {
    /// A checksum did not match (status, timestamp or data line).
    #[error("checksum mismatch in the {0}")]
    Checksum(&'static str),
    /// Structure or length is wrong.
    #[error("malformed reply: {0}")]
    Malformed(&'static str),
    /// Scan data did not decode.
    #[error("scan data: {0}")]
    Scan(ScanError),
}

impl DropReason {
    /// True when a checksum mismatch caused the drop.
    pub fn is_checksum(&self) -> bool {
        matches!(self, DropReason::Checksum(_) | DropReason::Scan(ScanError::Checksum { .. }))
    }
}

/// What one line completed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event<'a> {
    /// A non-scan reply.
    Reply(&'a Reply),
    /// A scan.
    Scan(Scan<'a>),
    /// A reply was dropped; the assembler resyncs on the next echo.
    Dropped(DropReason),
    /// A line outside any reply was skipped (garbage while resyncing).
    Skipped,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Waiting for an echo.
    Idle,
    /// Echo read; the status line comes next.
    Status,
    /// Scan reply: the timestamp line comes next.
    Timestamp,
    /// Scan reply: data lines until the empty line.
    Data,
    /// Text reply: body lines until the empty line.
    Text,
    /// A reply went wrong: skip to its empty line (or the next strong echo).
    Discard,
}

/// Assembles replies from lines. Reuses its buffers: no allocation per scan.
#[derive(Debug, Clone)]
pub struct ReplyAssembler {
    state: State,
    reply: Reply,
    timestamp_ms: u32,
    decoder: ScanDecoder,
}

impl Default for ReplyAssembler {
    fn default() -> Self {
        ReplyAssembler::new()
    }
}

/// An echo line strong enough to start a reply while discarding: a valid GD/GS/MD/MS request.
fn is_scan_echo(line: &[u8]) -> bool {
    matches!(Request::parse(line), Ok(p) if matches!(p.request, Request::Get { .. } | Request::Measure { .. }))
}

/// An echo candidate at Idle: a valid request, or 2 upper-case letters followed by printable text
/// (so refused commands still produce a reply the caller can see).
fn is_echo(line: &[u8]) -> bool {
    match line {
        [a, b, rest @ ..] => {
            a.is_ascii_uppercase() && b.is_ascii_uppercase() && rest.len() < 40 && rest.iter().all(|c| c.is_ascii_graphic() || *c == b' ')
        }
        _ => false,
    }
}

impl ReplyAssembler {
    /// An idle assembler.
    pub fn new() -> ReplyAssembler {
        ReplyAssembler { state: State::Idle, reply: Reply::default(), timestamp_ms: 0, decoder: ScanDecoder::new() }
    }

    /// Forgets any reply in progress.
    pub fn reset(&mut self) {
        self.state = State::Idle;
    }

    /// True while no reply is in progress.
    pub fn is_idle(&self) -> bool {
        self.state == State::Idle
    }

    /// Feeds a line from [`crate::LineReader`].
    pub fn push(&mut self, line: Line<'_>) -> Option<Event<'_>> {
        match line {
            Line::Text(text) => self.push_line(text),
            Line::TooLong => self.fail(DropReason::Malformed("line too long")),
        }
    }

    fn fail(&mut self, reason: DropReason) -> Option<Event<'_>> {
        match self.state {
            State::Idle => Some(Event::Skipped),
            _ => {
                self.state = State::Discard;
                Some(Event::Dropped(reason))
            }
        }
    }

    fn begin(&mut self, line: &[u8]) {
        self.reply.echo.clear();
        self.reply.echo.extend_from_slice(line);
        self.reply.request = Request::parse(line).ok().map(|p| p.request);
        self.reply.status = None;
        self.reply.body.clear();
        self.state = State::Status;
    }

    /// Feeds one line (terminator removed).
    pub fn push_line(&mut self, line: &[u8]) -> Option<Event<'_>> {
        if line.len() > MAX_LINE {
            return self.fail(DropReason::Malformed("line too long"));
        }
        match self.state {
            State::Idle => {
                if line.is_empty() {
                    None
                } else if is_echo(line) {
                    self.begin(line);
                    None
                } else {
                    Some(Event::Skipped)
                }
            }
            State::Discard => {
                if line.is_empty() {
                    self.state = State::Idle;
                } else if is_scan_echo(line) {
                    self.begin(line);
                }
                None
            }
            State::Status => self.on_status(line),
            State::Timestamp => self.on_timestamp(line),
            State::Data => self.on_data(line),
            State::Text => self.on_text(line),
        }
    }

    fn on_status(&mut self, line: &[u8]) -> Option<Event<'_>> {
        let status = match Status::parse(line) {
            Ok(s) => s,
            Err(StatusError::Checksum { .. }) => return self.fail(DropReason::Checksum("status line")),
            Err(StatusError::Length(_)) => {
                if is_echo(line) {
                    // The previous reply was cut short (lost lines): start over with this echo.
                    self.begin(line);
                    return Some(Event::Dropped(DropReason::Malformed("reply cut short before its status")));
                }
                return self.fail(DropReason::Malformed("status line is not 1 or 3 characters"));
            }
        };
        self.reply.status = Some(status);
        self.state = match (self.reply.request, status) {
            (Some(Request::Measure { encoding, range, .. }), Status::Code([b'9', b'9']))
            | (Some(Request::Get { encoding, range }), Status::Code([b'0', b'0'])) => {
                self.start_scan(encoding, range.values());
                State::Timestamp
            }
            _ => State::Text,
        };
        None
    }

    fn start_scan(&mut self, encoding: Encoding, values: usize) {
        self.decoder.start(encoding, values);
    }

    fn on_timestamp(&mut self, line: &[u8]) -> Option<Event<'_>> {
        if line.len() != 5 {
            return self.fail(DropReason::Malformed("timestamp line is not 4 characters + sum"));
        }
        if !checksum_ok(line) {
            return self.fail(DropReason::Checksum("timestamp line"));
        }
        match decode(&line[..4]) {
            Ok(t) => self.timestamp_ms = t,
            Err(_) => return self.fail(DropReason::Malformed("timestamp has a non-SCIP character")),
        }
        self.state = State::Data;
        None
    }

    fn on_data(&mut self, line: &[u8]) -> Option<Event<'_>> {
        if line.is_empty() {
            self.state = State::Idle;
            return match self.decoder.finish() {
                Ok(values) => match self.reply.request {
                    Some(request) => Some(Event::Scan(Scan { request, timestamp_ms: self.timestamp_ms, values })),
                    None => Some(Event::Dropped(DropReason::Malformed("scan without request"))),
                },
                Err(e) => Some(Event::Dropped(DropReason::Scan(e))),
            };
        }
        if let Err(e) = self.decoder.push_line(line) {
            if is_scan_echo(line) {
                // The empty line (or more) was lost: this is the next reply's echo.
                self.begin(line);
                return Some(Event::Dropped(DropReason::Malformed("scan cut short by the next echo")));
            }
            return self.fail(DropReason::Scan(e));
        }
        None
    }

    fn on_text(&mut self, line: &[u8]) -> Option<Event<'_>> {
        if line.is_empty() {
            self.state = State::Idle;
            return Some(Event::Reply(&self.reply));
        }
        if self.reply.body.len() >= MAX_TEXT_LINES {
            return self.fail(DropReason::Malformed("too many lines in a text reply"));
        }
        self.reply.body.push(line.to_vec());
        None
    }
}
