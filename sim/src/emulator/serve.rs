//! The serving loop: one thread per emulator. Reads requests from the pty, answers through the
//! [`Responder`], measures one scan per period on its own ms clock, injects faults, and unplugs /
//! replugs the pty.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use shared_types::Stamp;

use super::config::EmulatorConfig;
use super::faults::LineFaults;
use super::pty::{remove_symlink, replace_symlink, Pty};
use super::responder::{Action, Responder};
use super::source::{RangeSource, STEPS};
use super::EmulatorCounters;

/// Runtime commands from the handle.
#[derive(Debug, Clone, Copy)]
pub enum Control {
    /// Close the pty now and come back after this long.
    Unplug(Duration),
    /// Go silent for this long.
    Stall(Duration),
}

/// State shared with the handle.
#[derive(Debug, Default)]
pub struct Shared {
    /// Set by the handle to end the loop.
    pub stop: AtomicBool,
    /// What was served and injected.
    pub counters: Mutex<EmulatorCounters>,
    /// The current pty slave (None while unplugged).
    pub slave_path: Mutex<Option<PathBuf>>,
    /// The error that ended the loop, if any.
    pub error: Mutex<Option<String>>,
}

/// Output kept while the reader is slow (the tty's own buffer, ~18 KB on a Linux pty, is full;
/// measured with a raw-mode pty: 4095 bytes in the line discipline plus the flip buffers); beyond this, replies
/// are discarded (counted), as a sensor's buffer would overflow. Scans never pile up here: a new
/// scan replaces the unsent older ones ([`push`]).
const MAX_PENDING: usize = 256 * 1024;

/// The sensor's ms clock: `start + elapsed · (1 + drift)`, 24 bits (scip2.md §2).
struct SensorClock {
    origin: Stamp,
    start_ms: u32,
    rate: f64,
}

impl SensorClock {
    fn ms_at(&self, t: Stamp) -> u32 {
        let elapsed_ms = t.secs_since(self.origin).max(0.0) * 1e3 * self.rate;
        ((u64::from(self.start_ms) + elapsed_ms as u64) % u64::from(scip2::TIMESTAMP_MODULUS)) as u32
    }
}

struct Plugged {
    pty: Pty,
    responder: Responder,
    reader: scip2::LineReader,
    /// Output not yet taken by the pty, as whole replies.
    pending: Vec<u8>,
    /// Bytes of `pending` already written.
    sent: usize,
    /// End offset in `pending` of each queued reply, oldest first.
    reply_ends: VecDeque<usize>,
    /// Client fds on the slave at the last look.
    clients: i64,
}

impl Plugged {
    fn new(pty: Pty, responder: Responder) -> Plugged {
        Plugged { pty, responder, reader: scip2::LineReader::new(), pending: Vec::new(), sent: 0, reply_ends: VecDeque::new(), clients: 0 }
    }

    /// Looks at the slave's opens and closes; when the last client has gone, empties the tty
    /// and the queue (a real USB tty goes away with its last fd, so the next open starts clean).
    fn watch_clients(&mut self, shared: &Shared) {
        let before = self.clients;
        self.clients = self.pty.clients();
        if before > 0 && self.clients == 0 {
            let unread = self.pty.unread() + (self.pending.len() - self.sent);
            tracing::debug!("lidar emulator: the last client closed {}; {unread} unread bytes discarded", self.pty.slave_path().display());
            self.discard_all(shared);
        }
    }

    /// Discards everything not yet read: the tty's input queue and the unsent output.
    fn discard_all(&mut self, shared: &Shared) {
        let dropped = self.pty.unread() + (self.pending.len() - self.sent);
        self.pty.flush_input();
        self.pending.clear();
        self.reply_ends.clear();
        self.sent = 0;
        lock(&shared.counters).bytes_discarded += dropped as u64;
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Runs until `shared.stop`. `pty` is the first (already linked) pty.
pub fn run(config: EmulatorConfig, mut source: Box<dyn RangeSource>, pty: Pty, shared: Arc<Shared>, controls: Receiver<Control>) {
    let period_ns = (config.scan_period_s * 1e9) as u64;
    let new_responder = || Responder::new(config.model, &config.serial, config.start_in_scip11);
    let mut clock = SensorClock { origin: Stamp::now(), start_ms: config.clock_start_ms, rate: 1.0 + config.clock_drift_ppm * 1e-6 };
    let mut device = Some(Plugged::new(pty, new_responder()));
    let mut faults = LineFaults::new(&config.faults);
    let mut next_scan = Stamp::now().add_nanos(period_ns);
    let mut stall_until: Option<Stamp> = None;
    let mut replug_at: Option<Stamp> = None;
    let (mut stall_fired, mut unplug_fired) = (false, false);
    let mut ranges = [0u16; STEPS];
    let mut reply = Vec::with_capacity(8192);
    let mut buf = [0u8; 1024];

    while !shared.stop.load(Ordering::Relaxed) {
        let now = Stamp::now();
        let scans_sent = lock(&shared.counters).scan_replies;
        let mut unplug_for = None;
        while let Ok(c) = controls.try_recv() {
            match c {
                Control::Unplug(d) => unplug_for = Some(d),
                Control::Stall(d) => stall_until = Some(now.add_nanos(d.as_nanos() as u64)),
            }
        }
        if let Some(s) = config.faults.stall.filter(|s| !stall_fired && scans_sent >= s.after_scans) {
            stall_fired = true;
            stall_until = Some(now.add_secs_f64(s.duration_s));
        }
        if let Some(u) = config.faults.unplug.filter(|u| !unplug_fired && scans_sent >= u.after_scans) {
            unplug_fired = true;
            unplug_for = Some(Duration::from_secs_f64(u.duration_s));
        }
        if let Some(d) = unplug_for {
            if let Some(dev) = device.take() {
                remove_symlink(&config.link_path, dev.pty.slave_path());
                drop(dev);
                *lock(&shared.slave_path) = None;
                lock(&shared.counters).unplugs += 1;
            }
            replug_at = Some(now.add_nanos(d.as_nanos() as u64));
        }
        if let Some(at) = replug_at {
            if now < at {
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
            match Pty::open().and_then(|pty| replace_symlink(pty.slave_path(), &config.link_path).map(|()| pty)) {
                Ok(pty) => {
                    *lock(&shared.slave_path) = Some(pty.slave_path().to_path_buf());
                    device = Some(Plugged::new(pty, new_responder()));
                    // Power-on: the sensor clock restarts at 0.
                    clock = SensorClock { origin: Stamp::now(), start_ms: 0, rate: clock.rate };
                    next_scan = Stamp::now().add_nanos(period_ns);
                    replug_at = None;
                    let mut c = lock(&shared.counters);
                    c.replugs += 1;
                    c.replugged_at = Stamp::now();
                }
                Err(e) => {
                    *lock(&shared.error) = Some(format!("replug: {e}"));
                    return;
                }
            }
        }
        let Some(dev) = device.as_mut() else { continue };
        dev.watch_clients(&shared);
        if let Some(until) = stall_until {
            if now < until {
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            stall_until = None;
            lock(&shared.counters).stalls += 1;
            // The motor kept turning: resume on the scan grid, no burst of missed scans.
            while next_scan <= now {
                next_scan = next_scan.add_nanos(period_ns);
            }
        }

        let wait_ms = (next_scan.nanos_since(now) / 1_000_000).min(10) as i32;
        if let Err(e) = dev.pty.wait(wait_ms, dev.sent < dev.pending.len()) {
            *lock(&shared.error) = Some(format!("poll: {e}"));
            return;
        }
        // Requests.
        loop {
            match dev.pty.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    for &b in &buf[..n] {
                        if let Some(scip2::Line::Text(line)) = dev.reader.push(b) {
                            if line.is_empty() {
                                continue;
                            }
                            reply.clear();
                            let now_ms = clock.ms_at(Stamp::now());
                            if dev.responder.handle_line(line, now_ms, &mut reply) == Action::ResetClock {
                                clock = SensorClock { origin: Stamp::now(), start_ms: 0, rate: clock.rate };
                            }
                            lock(&shared.counters).commands += 1;
                            queue(dev, &mut faults, config.faults.scan_lines_only, &reply, &shared);
                        }
                    }
                }
                Err(e) => {
                    *lock(&shared.error) = Some(format!("read pty: {e}"));
                    return;
                }
            }
        }
        // Scans, one per period on the grid.
        let now = Stamp::now();
        if now >= next_scan {
            let scan_start = next_scan;
            while next_scan <= now {
                next_scan = next_scan.add_nanos(period_ns);
            }
            dev.pty.clear_exclusive();
            if dev.responder.wants_scan() {
                if source.fill(scan_start, &mut ranges) {
                    // Nobody holds the tty: the sensor keeps scanning but only its newest scan
                    // waits for the next open (looked at again here, after the requests, so a
                    // client that opened and wrote this round is seen).
                    dev.watch_clients(&shared);
                    if dev.clients == 0 {
                        dev.discard_all(&shared);
                    }
                    reply.clear();
                    let sent = dev.responder.on_scan(clock.ms_at(scan_start), &ranges, &mut reply);
                    {
                        let mut c = lock(&shared.counters);
                        c.scans_measured += 1;
                        c.scan_replies += sent as u64;
                    }
                    queue_scan(dev, &mut faults, &reply, &shared);
                } else {
                    lock(&shared.counters).source_ended = true;
                }
            }
        }
        // Output.
        while dev.sent < dev.pending.len() {
            match dev.pty.write(&dev.pending[dev.sent..]) {
                Ok(0) => break,
                Ok(n) => {
                    dev.sent += n;
                    lock(&shared.counters).bytes_sent += n as u64;
                }
                Err(e) => {
                    *lock(&shared.error) = Some(format!("write pty: {e}"));
                    return;
                }
            }
        }
        if dev.sent == dev.pending.len() {
            dev.pending.clear();
            dev.reply_ends.clear();
            dev.sent = 0;
        }
    }
    if let Some(dev) = device {
        remove_symlink(&config.link_path, dev.pty.slave_path());
    }
}

/// Queues one reply. A scan first drops the unsent replies queued before it (all but the one
/// being written, which must end whole for the stream to stay parseable): a reader that does not
/// read gets the newest scan after the tty's own buffer, never a backlog (issue 16).
fn push(dev: &mut Plugged, bytes: &[u8], faults: Option<&mut LineFaults>, is_scan: bool, shared: &Shared) {
    if is_scan && dev.sent < dev.pending.len() {
        let in_flight = dev.reply_ends.iter().position(|&end| end > dev.sent);
        let keep = match in_flight {
            Some(i) => {
                let start = if i == 0 { 0 } else { dev.reply_ends[i - 1] };
                if dev.sent > start {
                    dev.reply_ends.truncate(i + 1);
                    dev.reply_ends[i]
                } else {
                    dev.reply_ends.truncate(i);
                    dev.sent
                }
            }
            None => dev.pending.len(),
        };
        lock(&shared.counters).bytes_discarded += (dev.pending.len() - keep) as u64;
        dev.pending.truncate(keep);
    }
    if dev.pending.len() - dev.sent + bytes.len() > MAX_PENDING {
        lock(&shared.counters).bytes_discarded += bytes.len() as u64;
        return;
    }
    match faults {
        Some(f) => {
            let injected = f.apply(bytes, &mut dev.pending);
            let mut c = lock(&shared.counters);
            c.lines_corrupted += injected.corrupted;
            c.lines_dropped += injected.dropped;
        }
        None => dev.pending.extend_from_slice(bytes),
    }
    dev.reply_ends.push_back(dev.pending.len());
}

fn queue(dev: &mut Plugged, faults: &mut LineFaults, scan_lines_only: bool, bytes: &[u8], shared: &Shared) {
    let f = if scan_lines_only { None } else { Some(faults) };
    push(dev, bytes, f, false, shared);
}

fn queue_scan(dev: &mut Plugged, faults: &mut LineFaults, bytes: &[u8], shared: &Shared) {
    push(dev, bytes, Some(faults), true, shared);
}
