//! The serving loop: one thread per emulator. Reads requests from the pty, answers through the
//! [`Responder`], measures one scan per period on its own ms clock, injects faults, and unplugs /
//! replugs the pty.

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

/// Output kept while the reader is slow; beyond this, replies are discarded (counted), as a
/// sensor's buffer would overflow.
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
    pending: Vec<u8>,
    sent: usize,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Runs until `shared.stop`. `pty` is the first (already linked) pty.
pub fn run(config: EmulatorConfig, mut source: Box<dyn RangeSource>, pty: Pty, shared: Arc<Shared>, controls: Receiver<Control>) {
    let period_ns = (config.scan_period_s * 1e9) as u64;
    let new_responder = || Responder::new(config.model, &config.serial, config.start_in_scip11);
    let mut clock = SensorClock { origin: Stamp::now(), start_ms: config.clock_start_ms, rate: 1.0 + config.clock_drift_ppm * 1e-6 };
    let mut device = Some(Plugged { pty, responder: new_responder(), reader: scip2::LineReader::new(), pending: Vec::new(), sent: 0 });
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
                    device = Some(Plugged { pty, responder: new_responder(), reader: scip2::LineReader::new(), pending: Vec::new(), sent: 0 });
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
            dev.sent = 0;
        }
    }
    if let Some(dev) = device {
        remove_symlink(&config.link_path, dev.pty.slave_path());
    }
}

fn push(dev: &mut Plugged, bytes: &[u8], faults: Option<&mut LineFaults>, shared: &Shared) {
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
}

fn queue(dev: &mut Plugged, faults: &mut LineFaults, scan_lines_only: bool, bytes: &[u8], shared: &Shared) {
    let f = if scan_lines_only { None } else { Some(faults) };
    push(dev, bytes, f, shared);
}

fn queue_scan(dev: &mut Plugged, faults: &mut LineFaults, bytes: &[u8], shared: &Shared) {
    push(dev, bytes, Some(faults), shared);
}
