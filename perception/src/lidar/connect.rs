//! The connect sequence, as robust as urg_library's `urg_open`/`connect_urg_device` and
//! hokuyo_node's open (scip2.md §5): drain, `QT`; a SCIP 1.1 `E` → `SCIP2.0`; `0E` (stuck in
//! time-adjust mode) → `TM2`; any other refusal → `RS`; then `VV` and `PP` parsed and validated,
//! `TM0`/`TM1`×n/`TM2` to calibrate the clock, and `MD` to start streaming.

use std::path::PathBuf;
use std::time::Duration;

use scip2::{Encoding, Request, SensorParams, Status, StepRange, TimeControl, VersionInfo};
use shared_types::config::perception::Lidar;
use shared_types::Stamp;

use super::clock::{SensorClock, TimeSample};
use super::counters::LidarCounters;
use super::error::LidarError;
use super::session::{Seen, Session};

/// Reply timeout while connecting. urg_library uses 140 ms; a loaded host or a slow USB hub
/// needs more, and a missing reply only costs this once per attempt.
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(400);
/// TM1 round trips for the offset calibration.
const TIME_SAMPLES: usize = 5;

/// What the sensor said about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SensorInfo {
    /// The device path.
    pub path: PathBuf,
    /// VV.
    pub version: VersionInfo,
    /// PP (validated).
    pub params: SensorParams,
}

/// The MD request for a config: endless, no skip (scip2.md §3).
pub fn stream_request(config: &Lidar) -> Request {
    Request::Measure {
        encoding: Encoding::Three,
        range: StepRange { start: config.first_step.min(9999) as u16, end: config.last_step.min(9999) as u16, cluster: config.cluster.min(99) as u8 },
        skip: 0,
        scans: 0,
    }
}

fn refused(session: &Session, request: &Request, status: Status) -> LidarError {
    let line = request.to_line();
    LidarError::Status {
        path: session.path().to_path_buf(),
        command: String::from_utf8_lossy(&line[..line.len() - 1]).into_owned(),
        status: status.as_text(),
        meaning: status.meaning(request.command()),
    }
}

fn not_urg(session: &Session, reason: impl Into<String>) -> LidarError {
    LidarError::NotUrg { path: session.path().to_path_buf(), reason: reason.into() }
}

/// Runs the handshake on an open session; on success the sensor is streaming.
pub fn handshake(session: &mut Session, config: &Lidar, counters: &mut LidarCounters) -> Result<(SensorInfo, SensorClock), LidarError> {
    let mut garbage = Seen::default();
    // A partial command in the sensor's input buffer is ended by a bare LF (urg_library).
    session.write(b"\n")?;
    session.drain(Duration::from_millis(50), Duration::from_millis(400), counters)?;
    enter_scip20(session, counters, &mut garbage)?;

    let vv = ok_reply(session, &Request::Version, counters, &mut garbage)?;
    let version = VersionInfo::parse(&vv.body).map_err(|source| LidarError::Info { path: session.path().to_path_buf(), what: "VV", source })?;
    let pp = ok_reply(session, &Request::Params, counters, &mut garbage)?;
    let params = SensorParams::parse(&pp.body).map_err(|source| LidarError::Info { path: session.path().to_path_buf(), what: "PP", source })?;
    if !params.model.contains("URG") {
        return Err(not_urg(session, format!("PP reports model {:?}", params.model)));
    }

    let clock = calibrate(session, counters, &mut garbage)?;

    let md = stream_request(config);
    let ack = session.command(&md, COMMAND_TIMEOUT, counters, &mut garbage)?;
    match ack.status {
        Some(s) if s.is_ok() => {}
        Some(s) => return Err(refused(session, &md, s)),
        None => return Err(not_urg(session, "MD reply without status")),
    }
    Ok((SensorInfo { path: session.path().to_path_buf(), version, params }, clock))
}

fn ok_reply(session: &mut Session, request: &Request, counters: &mut LidarCounters, garbage: &mut Seen) -> Result<scip2::Reply, LidarError> {
    let reply = session.command(request, COMMAND_TIMEOUT, counters, garbage)?;
    match reply.status {
        Some(s) if s.is_ok() => Ok(reply),
        Some(s) => Err(refused(session, request, s)),
        None => Err(not_urg(session, "reply without status")),
    }
}

/// `QT` until it is acknowledged in SCIP 2.0, switching protocol or leaving TM mode as needed.
fn enter_scip20(session: &mut Session, counters: &mut LidarCounters, garbage: &mut Seen) -> Result<(), LidarError> {
    let mut last_error = None;
    for _attempt in 0..4 {
        match session.command(&Request::Quit, COMMAND_TIMEOUT, counters, garbage) {
            Ok(reply) => match reply.status {
                Some(s) if s == Status::OK => return Ok(()),
                Some(Status::Single(b'E')) => {
                    // SCIP 1.1 firmware: switch (the reply status is a bare `0`).
                    let r = session.command(&Request::Scip20, COMMAND_TIMEOUT, counters, garbage)?;
                    if !r.status.is_some_and(Status::is_ok) {
                        return Err(not_urg(session, "SCIP2.0 was not accepted"));
                    }
                    counters.scip11_switches += 1;
                }
                Some(Status::Code([b'0', b'E'])) => {
                    let _ = session.command(&Request::Time(TimeControl::Leave), COMMAND_TIMEOUT, counters, garbage)?;
                    counters.tm_mode_exits += 1;
                }
                Some(other) => {
                    last_error = Some(refused(session, &Request::Quit, other));
                    let _ = session.command(&Request::Reset, COMMAND_TIMEOUT, counters, garbage);
                }
                None => last_error = Some(not_urg(session, "QT reply without status")),
            },
            Err(e @ LidarError::Timeout { .. }) => {
                if garbage.only_garbage() {
                    return Err(not_urg(session, "it answers, but with lines that are not SCIP replies"));
                }
                // Maybe streaming at full rate or mid-reply: drain and try again.
                session.drain(Duration::from_millis(50), Duration::from_millis(400), counters)?;
                last_error = Some(e);
            }
            Err(e) => return Err(e),
        }
    }
    Err(last_error.unwrap_or_else(|| not_urg(session, "QT never acknowledged")))
}

/// TM0, TM1 × n, TM2: the sensor clock against the host clock (scip2.md §3 TM).
fn calibrate(session: &mut Session, counters: &mut LidarCounters, garbage: &mut Seen) -> Result<SensorClock, LidarError> {
    let enter = Request::Time(TimeControl::Enter);
    let r = session.command(&enter, COMMAND_TIMEOUT, counters, garbage)?;
    match r.status {
        Some(s) if s.is_ok() || s == Status::Code(*b"02") => {}
        Some(s) => return Err(refused(session, &enter, s)),
        None => return Err(not_urg(session, "TM0 reply without status")),
    }
    let mut samples = Vec::with_capacity(TIME_SAMPLES);
    for _ in 0..TIME_SAMPLES {
        let sent = Stamp::now();
        let r = session.command(&Request::Time(TimeControl::Read), COMMAND_TIMEOUT, counters, garbage)?;
        let received = Stamp::now();
        let Some(line) = r.body.first().filter(|l| l.len() == 5 && scip2::checksum_ok(l)) else {
            continue;
        };
        if let Ok(ms) = scip2::decode(&line[..4]) {
            samples.push(TimeSample { sent, sensor_ms: ms, received });
        }
    }
    let leave = Request::Time(TimeControl::Leave);
    let r = session.command(&leave, COMMAND_TIMEOUT, counters, garbage)?;
    if !r.status.is_some_and(Status::is_ok) {
        return Err(refused(session, &leave, r.status.unwrap_or(Status::Single(b'?'))));
    }
    SensorClock::calibrate(&samples).ok_or_else(|| LidarError::Info {
        path: session.path().to_path_buf(),
        what: "TM1",
        source: scip2::InfoError::Format { line: "no valid TM1 time line".into() },
    })
}
