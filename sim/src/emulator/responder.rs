//! The emulated sensor's protocol state machine: request lines in, reply bytes out (scip2.md §3).
//! Pure: no I/O and no clock; the serving loop passes the sensor time and the scans in.

use scip2::{write_scan_reply, Encoding, Request, SensorParams, Status, StepRange, TimeControl, VersionInfo};

use super::config::Model;
use super::source::STEPS;

/// Last step the URG-04LX can be asked for.
const MAX_STEP: u16 = 768;

/// The bit rate after power-on and `RS` (scip2.md §3, the II example: 19200 by default).
const DEFAULT_BIT_RATE: u32 = 19_200;

/// Bit rates `SS` takes on the URG-04LX (scip2.md §4: 38.4 kbps is not supported).
const BIT_RATES: [u32; 6] = [19_200, 57_600, 115_200, 250_000, 500_000, 750_000];

/// What the serving loop must do after a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing.
    None,
    /// `RS`: reset the sensor clock to 0.
    ResetClock,
}

#[derive(Debug, Clone)]
struct Stream {
    encoding: Encoding,
    range: StepRange,
    skip: u8,
    /// Scans still to send; None = until QT.
    remaining: Option<u32>,
    skip_left: u8,
    user: Vec<u8>,
}

#[derive(Debug, Clone)]
struct PendingGet {
    echo: Vec<u8>,
    encoding: Encoding,
    range: StepRange,
}

/// The sensor's protocol state.
#[derive(Debug, Clone)]
pub struct Responder {
    model: Model,
    version: VersionInfo,
    params: SensorParams,
    scip2: bool,
    laser_on: bool,
    time_adjust: bool,
    /// The RS-232C bit rate set by `SS` (over USB it changes nothing on the wire, but the sensor
    /// still keeps and reports it).
    bit_rate: u32,
    stream: Option<Stream>,
    pending_get: Vec<PendingGet>,
    values: Vec<u32>,
}

fn reply(out: &mut Vec<u8>, echo: &[u8], status: Status) {
    out.extend_from_slice(echo);
    out.push(b'\n');
    status.write_line(out);
}

impl Responder {
    /// A sensor just powered on.
    pub fn new(model: Model, serial: &str, start_in_scip11: bool) -> Responder {
        let (product, modl) = match model {
            Model::Urg04lx => ("SOKUIKI Sensor URG-04LX", "URG-04LX(Hokuyo Automatic Co.,Ltd.)"),
            _ => ("SOKUIKI Sensor URG-04LX-UG01(Simple-URG)", "URG-04LX-UG01(Simple-URG)(Hokuyo Automatic Co.,Ltd.)"),
        };
        let firmware = match model {
            Model::Urg04lx => "3.3.00(26/Jun./2009)",
            _ => "3.4.03(17/Dec./2012)",
        };
        Responder {
            model,
            version: VersionInfo {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: product.into(),
                firmware: firmware.into(),
                protocol: "SCIP 2.0".into(),
                serial: serial.into(),
            },
            params: SensorParams::urg_04lx(modl),
            scip2: !start_in_scip11,
            laser_on: false,
            time_adjust: false,
            bit_rate: DEFAULT_BIT_RATE,
            stream: None,
            pending_get: Vec::new(),
            values: Vec::with_capacity(STEPS),
        }
    }

    /// True when the next scan is needed (streaming or a GD/GS waiting).
    pub fn wants_scan(&self) -> bool {
        self.stream.is_some() || !self.pending_get.is_empty()
    }

    /// Handles one request line (terminator removed), appending the reply to `out`.
    pub fn handle_line(&mut self, line: &[u8], now_ms: u32, out: &mut Vec<u8>) -> Action {
        if line.is_empty() {
            return Action::None;
        }
        if self.model == Model::NotUrg {
            out.extend_from_slice(b"\r\nERROR\r\n");
            return Action::None;
        }
        if !self.scip2 {
            // SCIP 1.1 (urg_library's connect reads a 1-char status `E` as "SCIP 1.1 mode").
            if line == b"SCIP2.0" {
                self.scip2 = true;
                out.extend_from_slice(b"SCIP2.0\n0\n\n");
            } else {
                reply(out, line, Status::Single(b'E'));
                out.push(b'\n');
            }
            return Action::None;
        }
        let parsed = match Request::parse(line) {
            Ok(p) => p,
            Err(e) => {
                reply(out, line, e.status());
                out.push(b'\n');
                return Action::None;
            }
        };
        let mut action = Action::None;
        let status = match parsed.request {
            Request::Time(t) => self.time(t, line, now_ms, out),
            // In time-adjust mode every other command is refused (urg_library reads `0E` to
            // QT as "stuck in TM mode" and sends TM2).
            _ if self.time_adjust => Some(Status::Code(*b"0E")),
            Request::Scip20 => Some(Status::Code(*b"0E")),
            Request::Version => {
                reply(out, line, Status::OK);
                self.version.write(out);
                None
            }
            Request::Params => {
                reply(out, line, Status::OK);
                self.params.write(out);
                None
            }
            Request::Info => {
                reply(out, line, Status::OK);
                self.write_info(now_ms, out);
                None
            }
            Request::LaserOn => {
                if self.laser_on {
                    Some(Status::Code(*b"02"))
                } else {
                    self.laser_on = true;
                    Some(Status::OK)
                }
            }
            Request::Quit => {
                self.stop();
                Some(Status::OK)
            }
            Request::Reset => {
                self.stop();
                self.bit_rate = DEFAULT_BIT_RATE;
                action = Action::ResetClock;
                Some(Status::OK)
            }
            Request::Get { encoding, range } => match Self::check_range(range) {
                Some(bad) => Some(bad),
                None if !self.laser_on => Some(Status::Code(*b"10")),
                // A second GD/GS before the first is answered ("sent together"): the sensor
                // answers it with an error (scip2.md §1, Spec §8); 0B = "command repeated" (§9).
                None if !self.pending_get.is_empty() => Some(Status::Code(*b"0B")),
                None => {
                    self.pending_get.push(PendingGet { echo: line.to_vec(), encoding, range });
                    None
                }
            },
            Request::Measure { encoding, range, skip, scans } => match Self::check_range(range) {
                Some(bad) => Some(bad),
                None => {
                    // MD switches the laser on itself (and off after the last scan).
                    self.laser_on = true;
                    let remaining = if scans == 0 { None } else { Some(u32::from(scans)) };
                    self.stream = Some(Stream { encoding, range, skip, remaining, skip_left: 0, user: parsed.user.to_vec() });
                    Some(Status::OK)
                }
            },
            // 03 = already at that rate (scip2.md §3; urg_library accepts 0, 3 and 4).
            Request::BitRate(rate) if rate == self.bit_rate => Some(Status::Code(*b"03")),
            Request::BitRate(rate) if BIT_RATES.contains(&rate) => {
                self.bit_rate = rate;
                Some(Status::OK)
            }
            Request::BitRate(_) => Some(Status::Code(*b"02")),
            Request::MotorSpeed(s) => Some(if s <= 10 || s == 99 { Status::OK } else { Status::Code(*b"01") }),
            Request::Sensitivity(s) => Some(if s <= 1 { Status::OK } else { Status::Code(*b"01") }),
        };
        if let Some(status) = status {
            reply(out, line, status);
        }
        if !matches!(parsed.request, Request::Get { .. }) || status.is_some() {
            out.push(b'\n');
        }
        action
    }

    fn check_range(range: StepRange) -> Option<Status> {
        if range.end > MAX_STEP {
            Some(Status::Code(*b"04"))
        } else if range.end < range.start {
            Some(Status::Code(*b"05"))
        } else {
            None
        }
    }

    fn stop(&mut self) {
        self.stream = None;
        self.pending_get.clear();
        self.laser_on = false;
    }

    fn time(&mut self, t: TimeControl, line: &[u8], now_ms: u32, out: &mut Vec<u8>) -> Option<Status> {
        match (t, self.time_adjust) {
            (TimeControl::Enter, true) => Some(Status::Code(*b"02")),
            (TimeControl::Enter, false) => {
                self.stop();
                self.time_adjust = true;
                Some(Status::OK)
            }
            (TimeControl::Read, false) => Some(Status::Code(*b"04")),
            (TimeControl::Read, true) => {
                reply(out, line, Status::OK);
                scip2::write_timestamp_line(now_ms, out);
                None
            }
            (TimeControl::Leave, false) => Some(Status::Code(*b"03")),
            (TimeControl::Leave, true) => {
                self.time_adjust = false;
                Some(Status::OK)
            }
        }
    }

    fn write_info(&self, now_ms: u32, out: &mut Vec<u8>) {
        use scip2::info::write_kv;
        write_kv("MODL", &self.params.model, out);
        write_kv("LASR", if self.laser_on { "ON" } else { "OFF" }, out);
        write_kv("SCSP", "Initial(600[rpm])<-Default setting by user", out);
        write_kv("MESM", if self.stream.is_some() { "Measuring by Normal Mode" } else { "IDLE" }, out);
        // The real II shows `19200[bps]<-Default setting by user` at the default; after an SS
        // we show the rate alone (assumption: the changed-rate text is in no source we have).
        if self.bit_rate == DEFAULT_BIT_RATE {
            write_kv("SBPS", "19200[bps]<-Default setting by user", out);
        } else {
            write_kv("SBPS", &format!("{}[bps]", self.bit_rate), out);
        }
        // The real II example shows `TIME:081615`; we send the ms clock as 6 hex digits (an
        // assumption: the Spec's format is not in scip2.md; no driver reads this field).
        write_kv("TIME", &format!("{:06X}", now_ms & 0x00FF_FFFF), out);
        write_kv("STAT", "Sensor works well.", out);
    }

    /// One scan was measured (step 0 at sensor time `timestamp_ms`): appends the replies it
    /// produces (a waiting GD/GS, and the MD/MS stream unless this scan is skipped).
    pub fn on_scan(&mut self, timestamp_ms: u32, ranges_mm: &[u16; STEPS], out: &mut Vec<u8>) -> usize {
        let mut sent = 0;
        for get in std::mem::take(&mut self.pending_get) {
            cluster_values(ranges_mm, get.range, &mut self.values);
            write_scan_reply(&get.echo, Status::OK, timestamp_ms, &self.values, get.encoding, out);
            sent += 1;
        }
        let Some(stream) = self.stream.as_mut() else { return sent };
        if stream.skip_left > 0 {
            stream.skip_left -= 1;
            return sent;
        }
        stream.skip_left = stream.skip;
        // The echo carries the remaining scans, N−1 … 0, in place of the count (scip2.md §3).
        let remaining_field = match stream.remaining.as_mut() {
            Some(n) => {
                *n = n.saturating_sub(1);
                *n
            }
            None => 0,
        };
        let command = if stream.encoding == Encoding::Three { "MD" } else { "MS" };
        let mut echo = format!(
            "{command}{:04}{:04}{:02}{}{:02}",
            stream.range.start, stream.range.end, stream.range.cluster, stream.skip, remaining_field.min(99)
        )
        .into_bytes();
        if !stream.user.is_empty() {
            echo.push(b';');
            echo.extend_from_slice(&stream.user);
        }
        cluster_values(ranges_mm, stream.range, &mut self.values);
        write_scan_reply(&echo, Status::SCAN_DATA, timestamp_ms, &self.values, stream.encoding, out);
        sent += 1;
        if stream.remaining == Some(0) {
            self.stream = None;
            self.laser_on = false;
        }
        sent
    }
}

/// The values of `range`: with cluster > 1 each is the smallest non-error value of its group
/// (all errors: the smallest code) (scip2.md §3, clustering).
fn cluster_values(ranges_mm: &[u16; STEPS], range: StepRange, out: &mut Vec<u32>) {
    out.clear();
    let start = usize::from(range.start).min(STEPS);
    let end = (usize::from(range.end) + 1).min(STEPS);
    for group in ranges_mm[start..end].chunks(range.cluster_size()) {
        let valid = group.iter().copied().filter(|&r| r >= 20).min();
        let value = valid.or_else(|| group.iter().copied().min()).unwrap_or(0);
        out.push(u32::from(value));
    }
}
