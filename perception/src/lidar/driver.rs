//! The driver: connect, stream, and recover from every fault without restarting the process
//! (issue 3). One `poll` call runs the state machine until a scan arrives or its timeout passes.

use std::time::{Duration, Instant};

use scip2::{Event, Request, Status};
use shared_types::config::perception::Lidar;

use super::clock::SensorClock;
use super::connect::{handshake, stream_request, SensorInfo};
use super::counters::LidarCounters;
use super::error::LidarError;
use super::scan::{LidarScan, MAX_BEAMS};
use super::session::Session;

/// Restarts of the stream that brought no data before the device is reopened.
const RESTARTS_BEFORE_RECONNECT: u32 = 3;

/// Where the driver is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LidarState {
    /// No device open; the next attempt is scheduled.
    Disconnected,
    /// Streaming scans.
    Streaming,
}

struct Streaming {
    session: Session,
    clock: SensorClock,
    request: Request,
    period: Duration,
    step_period_s: f64,
    restarts_without_data: u32,
}

/// The URG-04LX driver over a serial device.
pub struct LidarDriver {
    config: Lidar,
    stream: Option<Box<Streaming>>,
    info: Option<SensorInfo>,
    counters: LidarCounters,
    last_error: Option<LidarError>,
    backoff: Duration,
    next_attempt: Instant,
    /// The device path was absent at the last failure: watch for it to reappear.
    path_absent: bool,
    scan: Box<LidarScan>,
}

impl std::fmt::Debug for LidarDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LidarDriver").field("device", &self.config.device).field("state", &self.state()).field("counters", &self.counters).finish_non_exhaustive()
    }
}

enum Outcome {
    Scan,
    Failed(LidarError),
}

impl LidarDriver {
    /// A driver for `config.device`. Nothing is opened until [`LidarDriver::poll`].
    pub fn new(config: Lidar) -> LidarDriver {
        let backoff = Duration::from_secs_f64(config.reconnect_initial_s.max(0.001));
        LidarDriver { config, stream: None, info: None, counters: LidarCounters::default(), last_error: None, backoff, next_attempt: Instant::now(), path_absent: false, scan: Box::new(LidarScan::empty()) }
    }

    /// Connected or not.
    pub fn state(&self) -> LidarState {
        if self.stream.is_some() {
            LidarState::Streaming
        } else {
            LidarState::Disconnected
        }
    }

    /// The counters.
    pub fn counters(&self) -> LidarCounters {
        self.counters
    }

    /// The sensor's VV/PP of the current (or last) connection.
    pub fn info(&self) -> Option<&SensorInfo> {
        self.info.as_ref()
    }

    /// The last error (kept until the next successful connect).
    pub fn last_error(&self) -> Option<&LidarError> {
        self.last_error.as_ref()
    }

    /// Runs until a scan arrives (returned) or `timeout` passes (None). Connects, reconnects,
    /// restarts the stream and resyncs as needed on the way. A connect attempt runs to its end
    /// (typically tens of ms, at most a few seconds against a silent device), so `timeout` can be
    /// overrun by one handshake. Not real-time safe (it may allocate while connecting).
    pub fn poll(&mut self, timeout: Duration) -> Option<&LidarScan> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            if self.stream.is_none() {
                // A vanished device is retried as soon as its path is back (a cheap stat every
                // 20 ms), not only when the backoff expires: replug recovers in one handshake.
                if now >= self.next_attempt || (self.path_absent && self.config.device.exists()) {
                    self.connect();
                    continue;
                }
                if now >= deadline {
                    return None;
                }
                std::thread::sleep((self.next_attempt.min(deadline) - now).min(Duration::from_millis(20)));
                continue;
            }
            if now >= deadline {
                return None;
            }
            match self.read_stream(deadline) {
                Some(Outcome::Scan) => return Some(&*self.scan),
                Some(Outcome::Failed(e)) => self.disconnect(e),
                None => {}
            }
        }
    }

    fn connect(&mut self) {
        let result = Session::open(&self.config.device, self.config.baud_rate).and_then(|mut session| {
            let (info, clock) = handshake(&mut session, &self.config, &mut self.counters)?;
            Ok((session, info, clock))
        });
        match result {
            Ok((session, info, clock)) => {
                tracing::info!(device = %self.config.device.display(), product = %info.version.product, serial = %info.version.serial, "lidar streaming");
                let period = Duration::from_secs_f64(info.params.scan_period_s());
                let step_period_s = info.params.step_period_s();
                self.stream = Some(Box::new(Streaming { session, clock, request: stream_request(&self.config), period, step_period_s, restarts_without_data: 0 }));
                self.info = Some(info);
                self.counters.connects += 1;
                self.last_error = None;
                self.path_absent = false;
                self.backoff = Duration::from_secs_f64(self.config.reconnect_initial_s.max(0.001));
            }
            Err(e) => {
                self.counters.connect_failures += 1;
                if matches!(e, LidarError::NotUrg { .. }) {
                    self.counters.not_urg += 1;
                }
                tracing::warn!(error = %e, retry_in_s = self.backoff.as_secs_f64(), "lidar connect failed");
                self.last_error = Some(e);
                self.path_absent = !self.config.device.exists();
                self.next_attempt = Instant::now() + self.backoff;
                self.backoff = (self.backoff * 2).min(Duration::from_secs_f64(self.config.reconnect_max_s.max(0.001)));
            }
        }
    }

    fn disconnect(&mut self, e: LidarError) {
        if matches!(e, LidarError::Gone { .. }) {
            self.counters.device_lost += 1;
        }
        tracing::warn!(error = %e, "lidar stream lost, reconnecting");
        self.last_error = Some(e);
        self.stream = None;
        self.path_absent = !self.config.device.exists();
        self.next_attempt = Instant::now() + self.backoff;
    }

    /// Reads the stream until a scan, a failure, or the deadline / a stall check is due.
    fn read_stream(&mut self, deadline: Instant) -> Option<Outcome> {
        let stream = self.stream.as_deref_mut()?;
        let stall_after = stream.period * self.config.stall_periods.max(1);
        let stall_at = stream.session.last_rx() + stall_after;
        if Instant::now() >= stall_at {
            // No data for `stall_periods` scan periods: restart streaming (QT, MD), forget any
            // half-read reply; after a few fruitless restarts, reopen the device.
            self.counters.stall_restarts += 1;
            stream.restarts_without_data += 1;
            if stream.restarts_without_data > RESTARTS_BEFORE_RECONNECT {
                let path = stream.session.path().to_path_buf();
                return Some(Outcome::Failed(LidarError::Timeout { path, command: "scan data (stream restarts failed)".into(), timeout_ms: stall_after.as_millis() as u64 }));
            }
            stream.session.reset_parsers();
            let request = stream.request;
            let restart = stream.session.send(&Request::Quit).and_then(|()| stream.session.send(&request));
            if let Err(e) = restart {
                return Some(Outcome::Failed(e));
            }
            // Count the stall period from the restart.
            stream.session.touch();
            return None;
        }
        let until = deadline.min(stall_at);
        let counters = &mut self.counters;
        let scan = &mut *self.scan;
        let config = &self.config;
        let front_step = self.info.as_ref().map_or(384, |i| i.params.front_step as u16);
        let step_angle = self.info.as_ref().map_or(std::f64::consts::TAU / 1024.0, |i| std::f64::consts::TAU / f64::from(i.params.angular_resolution.max(1)));
        let Streaming { session, clock, request, step_period_s, restarts_without_data, .. } = stream;
        let result = session.next_event(until, counters, |event, received, counters| match event {
            Event::Scan(s) => {
                let same = matches!((s.request, *request), (Request::Measure { encoding: a, range: ra, .. }, Request::Measure { encoding: b, range: rb, .. }) if a == b && ra == rb);
                if !same {
                    // An echo corrupted into another valid request: not our stream's scan.
                    counters.malformed += 1;
                    return None;
                }
                let wraps = clock.wraps();
                let (unwrapped, step0) = clock.observe(s.timestamp_ms, received);
                let n = s.values.len().min(MAX_BEAMS);
                for (slot, &v) in scan.ranges_mm.iter_mut().zip(&s.values[..n]) {
                    *slot = v.min(u32::from(u16::MAX)) as u16;
                }
                scan.len = n;
                scan.seq = counters.scans;
                scan.sensor_ms = s.timestamp_ms;
                scan.sensor_ms_unwrapped = unwrapped;
                scan.first_step = config.first_step as u16;
                scan.cluster = config.cluster.max(1) as u16;
                scan.step_period_s = *step_period_s;
                scan.step_angle_rad = step_angle;
                scan.front_step = front_step;
                scan.scan_stamp = step0.add_secs_f64(f64::from(config.first_step) * *step_period_s);
                scan.received_stamp = received;
                counters.scans += 1;
                counters.timestamp_wraps += clock.wraps() - wraps;
                *restarts_without_data = 0;
                Some(Outcome::Scan)
            }
            Event::Reply(r) => {
                *restarts_without_data = 0;
                match r.status {
                    Some(st) if st.is_ok() || st == Status::SCAN_DATA => None,
                    Some(st) => {
                        // MD refused or a hardware-fault status in the stream.
                        counters.stream_errors += 1;
                        let cmd = String::from_utf8_lossy(&r.echo).into_owned();
                        tracing::warn!(command = %cmd, status = %st.as_text(), meaning = st.meaning(r.command()), "lidar stream error status");
                        None
                    }
                    None => None,
                }
            }
            _ => None,
        });
        match result {
            Ok(Some(outcome)) => Some(outcome),
            Ok(None) => None,
            Err(e) => Some(Outcome::Failed(e)),
        }
    }
}
