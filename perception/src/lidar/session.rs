//! One open device: the serial port, the shared codec's line reader and reply assembler, and
//! command/reply exchange with timeouts. All reading goes through [`Session::next_event`].

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use scip2::{DropReason, Event, LineReader, ReplyAssembler, Request};
use serialport::SerialPort;
use shared_types::Stamp;

use super::counters::LidarCounters;
use super::error::{is_gone, LidarError};

/// Longest single read wait, so stall checks run often enough.
const READ_SLICE: Duration = Duration::from_millis(20);

/// An open device.
pub struct Session {
    path: PathBuf,
    port: serialport::TTYPort,
    reader: LineReader,
    assembler: ReplyAssembler,
    buf: Box<[u8; 4096]>,
    start: usize,
    end: usize,
    received: Stamp,
    last_rx: Instant,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session").field("path", &self.path).finish_non_exhaustive()
    }
}

impl Session {
    /// Opens `path` (8N1, no flow control; the bit rate is ignored over USB, scip2.md §4).
    pub fn open(path: &Path, baud_rate: u32) -> Result<Session, LidarError> {
        let port = serialport::new(path.to_string_lossy(), baud_rate)
            .timeout(READ_SLICE)
            .open_native()
            .map_err(|source| match source.kind() {
                serialport::ErrorKind::Io(kind) if is_gone(&std::io::Error::from(kind)) => {
                    LidarError::Gone { path: path.to_path_buf(), source: std::io::Error::new(kind, source.description.clone()) }
                }
                serialport::ErrorKind::NoDevice => LidarError::Gone { path: path.to_path_buf(), source: std::io::Error::new(std::io::ErrorKind::NotFound, source.description.clone()) },
                _ => LidarError::Open { path: path.to_path_buf(), source },
            })?;
        // Bytes queued before we opened (a scan stream a crashed predecessor left running)
        // belong to no request of ours; dropping them spares the parser a burst of garbage.
        // The handshake's QT + drain still copes if this fails (scip2.md §4), so it is not fatal.
        if let Err(e) = serialport::SerialPort::clear(&port, serialport::ClearBuffer::Input) {
            tracing::debug!(path = %path.display(), error = %e, "could not flush the serial input queue");
        }
        Ok(Session {
            path: path.to_path_buf(),
            port,
            reader: LineReader::new(),
            assembler: ReplyAssembler::new(),
            buf: Box::new([0; 4096]),
            start: 0,
            end: 0,
            received: Stamp::ZERO,
            last_rx: Instant::now(),
        })
    }

    /// The device path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// When the last byte arrived.
    pub fn last_rx(&self) -> Instant {
        self.last_rx
    }

    /// Forgets buffered bytes and any half-read reply (after a stall).
    pub fn reset_parsers(&mut self) {
        self.start = 0;
        self.end = 0;
        self.reader.reset();
        self.assembler.reset();
    }

    fn io_error(&self, source: std::io::Error) -> LidarError {
        if is_gone(&source) {
            LidarError::Gone { path: self.path.clone(), source }
        } else {
            LidarError::Io { path: self.path.clone(), source }
        }
    }

    /// Writes bytes.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), LidarError> {
        self.port.write_all(bytes).map_err(|e| self.io_error(e))
    }

    /// Sends a request line.
    pub fn send(&mut self, request: &Request) -> Result<(), LidarError> {
        self.write(&request.to_line())
    }

    /// Reads until `handle` returns Some for an event, or `deadline`. Garbage and drops are
    /// counted here. `handle` gets each event with the host time its bytes arrived.
    pub fn next_event<R>(
        &mut self,
        deadline: Instant,
        counters: &mut LidarCounters,
        mut handle: impl FnMut(Event<'_>, Stamp, &mut LidarCounters) -> Option<R>,
    ) -> Result<Option<R>, LidarError> {
        loop {
            while self.start < self.end {
                let byte = self.buf[self.start];
                self.start += 1;
                let Some(line) = self.reader.push(byte) else { continue };
                let Some(event) = self.assembler.push(line) else { continue };
                match event {
                    Event::Skipped => counters.garbage_lines += 1,
                    Event::Dropped(reason) => count_drop(counters, reason),
                    _ => {}
                }
                if let Some(r) = handle(event, self.received, counters) {
                    return Ok(Some(r));
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let wait = (deadline - now).clamp(Duration::from_millis(1), READ_SLICE);
            if self.port.timeout() != wait {
                self.port.set_timeout(wait).map_err(|e| LidarError::Io { path: self.path.clone(), source: e.into() })?;
            }
            match self.port.read(&mut self.buf[..]) {
                Ok(0) => return Err(self.io_error(std::io::Error::from(std::io::ErrorKind::UnexpectedEof))),
                Ok(n) => {
                    self.received = Stamp::now();
                    self.last_rx = Instant::now();
                    self.start = 0;
                    self.end = n;
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut || e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io_error(e)),
            }
        }
    }

    /// Reads and discards until `quiet` passes without a byte, or `limit` (scip2.md §5: drain
    /// before QT, like urg_library).
    pub fn drain(&mut self, quiet: Duration, limit: Duration, counters: &mut LidarCounters) -> Result<(), LidarError> {
        let end = Instant::now() + limit;
        loop {
            let before = self.last_rx;
            let deadline = (Instant::now() + quiet).min(end);
            self.next_event(deadline, counters, |_, _, _| None::<()>)?;
            if self.last_rx == before || Instant::now() >= end {
                self.reset_parsers();
                return Ok(());
            }
        }
    }

    /// Sends `request` and waits for the reply whose echo is that request (other replies and
    /// scans in flight are skipped, hokuyo_node's "read line after" rule). `seen` records whether
    /// valid SCIP replies and/or other lines arrived meanwhile (to tell "not a URG" from silence).
    pub fn command(&mut self, request: &Request, timeout: Duration, counters: &mut LidarCounters, seen: &mut Seen) -> Result<scip2::Reply, LidarError> {
        let line = request.to_line();
        let echo = &line[..line.len() - 1];
        self.send(request)?;
        let deadline = Instant::now() + timeout;
        let reply = self.next_event(deadline, counters, |event, _, _| match event {
            Event::Reply(r) if r.echo == echo => Some(r.clone()),
            Event::Reply(_) | Event::Scan(_) => {
                seen.valid = true;
                None
            }
            Event::Skipped | Event::Dropped(_) => {
                seen.other = true;
                None
            }
        })?;
        if let Some(reply) = reply {
            seen.valid = true;
            return Ok(reply);
        }
        if !self.assembler.is_idle() || self.reader.pending() > 0 {
            // Something that looked like the start of a reply never completed.
            seen.other = true;
        }
        Err(LidarError::Timeout { path: self.path.clone(), command: String::from_utf8_lossy(echo).into_owned(), timeout_ms: timeout.as_millis() as u64 })
    }
}

/// What arrived during commands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Seen {
    /// Valid SCIP replies or scans.
    pub valid: bool,
    /// Lines that are not SCIP replies, or replies that broke off.
    pub other: bool,
}

impl Seen {
    /// Lines came, but never a valid SCIP reply: not a URG.
    pub fn only_garbage(&self) -> bool {
        self.other && !self.valid
    }
}

fn count_drop(counters: &mut LidarCounters, reason: DropReason) {
    if reason.is_checksum() {
        counters.checksum_errors += 1;
    } else {
        counters.malformed += 1;
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        // serialport sets TIOCEXCL on open but does not clear it on close; a pty whose other side
        // keeps the tty alive (the emulator) would then refuse non-root reopens with EBUSY.
        let _ = self.port.set_exclusive(false);
    }
}

impl Session {
    /// Restarts the silence timer (after a stream restart).
    pub fn touch(&mut self) {
        self.last_rx = Instant::now();
    }
}
