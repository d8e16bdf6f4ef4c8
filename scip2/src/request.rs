//! Requests: encoding (driver) and parsing (emulator; also the echo of a reply) (scip2.md §1, §3).

use std::fmt::Write as _;

use crate::encoding::Encoding;
use crate::status::Status;

/// Steps and cluster count of a GD/GS/MD/MS request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StepRange {
    /// First step (0…9999 on the wire; 0…768 on the URG-04LX).
    pub start: u16,
    /// Last step.
    pub end: u16,
    /// Cluster count 0…99 as sent; 0 is treated as 1 (urg_library, hokuyo_node).
    pub cluster: u8,
}

impl StepRange {
    /// Steps per value (the cluster count, 0 read as 1).
    pub fn cluster_size(&self) -> usize {
        usize::from(self.cluster.max(1))
    }

    /// Number of values in the reply: ⌈(end − start + 1) / cluster⌉; 0 when end < start.
    pub fn values(&self) -> usize {
        if self.end < self.start {
            return 0;
        }
        let steps = usize::from(self.end - self.start) + 1;
        steps.div_ceil(self.cluster_size())
    }
}

/// TM control codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TimeControl {
    /// `TM0`: enter time-adjust mode.
    Enter,
    /// `TM1`: read the sensor time.
    Read,
    /// `TM2`: leave time-adjust mode.
    Leave,
}

/// A SCIP 2.0 request (the URG-04LX command set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Request {
    /// `SCIP2.0`: switch from SCIP 1.1.
    Scip20,
    /// `VV`: version information.
    Version,
    /// `PP`: sensor parameters.
    Params,
    /// `II`: status information.
    Info,
    /// `BM`: laser on.
    LaserOn,
    /// `QT`: laser off, stop streaming.
    Quit,
    /// `RS`: reset.
    Reset,
    /// `TM0/1/2`.
    Time(TimeControl),
    /// `GD`/`GS`: one scan.
    Get {
        /// 3 chars (GD) or 2 (GS).
        encoding: Encoding,
        /// Steps.
        range: StepRange,
    },
    /// `MD`/`MS`: streaming.
    Measure {
        /// 3 chars (MD) or 2 (MS).
        encoding: Encoding,
        /// Steps.
        range: StepRange,
        /// Scans skipped between outputs (0–9).
        skip: u8,
        /// Number of scans (0 = until QT). In a scan reply's echo: the remaining scans.
        scans: u8,
    },
    /// `SSbbbbbb`: bit rate.
    BitRate(u32),
    /// `CRnn`: motor speed.
    MotorSpeed(u8),
    /// `HSn`: sensitivity.
    Sensitivity(u8),
}

/// Why a request line is refused; [`RequestError::status`] is what the sensor answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// Not a command of this sensor (`0E`).
    #[error("undefined command")]
    Undefined,
    /// Parameters missing or of the wrong length (`0C`).
    #[error("wrong number of parameter characters")]
    Parameters,
    /// User string longer than 16 characters (`0G`).
    #[error("user string longer than 16 characters")]
    UserStringTooLong,
    /// Invalid character in the user string (`0H`).
    #[error("invalid character in the user string")]
    UserStringChar,
    /// A parameter field is not numeric / not valid: the command's own status 01…07.
    #[error("parameter field {0} is invalid")]
    Field(u8),
}

impl RequestError {
    /// The status the sensor replies with (Spec §8–§9).
    pub fn status(self) -> Status {
        match self {
            RequestError::Undefined => Status::Code(*b"0E"),
            RequestError::Parameters => Status::Code(*b"0C"),
            RequestError::UserStringTooLong => Status::Code(*b"0G"),
            RequestError::UserStringChar => Status::Code(*b"0H"),
            RequestError::Field(n) => {
                let n = n.min(99);
                Status::Code([b'0' + n / 10, b'0' + n % 10])
            }
        }
    }
}

/// A parsed request line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parsed<'a> {
    /// The request.
    pub request: Request,
    /// The user string after `;` (empty when none).
    pub user: &'a [u8],
}

fn digits(field: &[u8], code: u8) -> Result<u32, RequestError> {
    if field.is_empty() || !field.iter().all(u8::is_ascii_digit) {
        return Err(RequestError::Field(code));
    }
    Ok(field.iter().fold(0u32, |acc, &d| acc * 10 + u32::from(d - b'0')))
}

fn valid_user_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b' ' | b'.' | b'_' | b'+' | b'@')
}

impl Request {
    /// The two command letters (`SC` for `SCIP2.0`).
    pub fn command(&self) -> [u8; 2] {
        match self {
            Request::Scip20 => *b"SC",
            Request::Version => *b"VV",
            Request::Params => *b"PP",
            Request::Info => *b"II",
            Request::LaserOn => *b"BM",
            Request::Quit => *b"QT",
            Request::Reset => *b"RS",
            Request::Time(_) => *b"TM",
            Request::Get { encoding: Encoding::Three, .. } => *b"GD",
            Request::Get { encoding: Encoding::Two, .. } => *b"GS",
            Request::Measure { encoding: Encoding::Three, .. } => *b"MD",
            Request::Measure { encoding: Encoding::Two, .. } => *b"MS",
            Request::BitRate(_) => *b"SS",
            Request::MotorSpeed(_) => *b"CR",
            Request::Sensitivity(_) => *b"HS",
        }
    }

    /// Appends the request line without terminator (numbers are zero-padded and, if too large
    /// for their field, clamped to its maximum).
    pub fn write(&self, out: &mut String) {
        let c = self.command();
        let letters = [char::from(c[0]), char::from(c[1])];
        match *self {
            Request::Scip20 => out.push_str("SCIP2.0"),
            Request::Time(t) => {
                let d = match t {
                    TimeControl::Enter => 0,
                    TimeControl::Read => 1,
                    TimeControl::Leave => 2,
                };
                let _ = write!(out, "TM{d}");
            }
            Request::Get { range, .. } => {
                let _ = write!(out, "{}{}{:04}{:04}{:02}", letters[0], letters[1], range.start.min(9999), range.end.min(9999), range.cluster.min(99));
            }
            Request::Measure { range, skip, scans, .. } => {
                let _ = write!(
                    out,
                    "{}{}{:04}{:04}{:02}{}{:02}",
                    letters[0],
                    letters[1],
                    range.start.min(9999),
                    range.end.min(9999),
                    range.cluster.min(99),
                    skip.min(9),
                    scans.min(99)
                );
            }
            Request::BitRate(b) => {
                let _ = write!(out, "SS{:06}", b.min(999_999));
            }
            Request::MotorSpeed(s) => {
                let _ = write!(out, "CR{:02}", s.min(99));
            }
            Request::Sensitivity(s) => {
                let _ = write!(out, "HS{}", s.min(9));
            }
            _ => {
                out.push(letters[0]);
                out.push(letters[1]);
            }
        }
    }

    /// The request line with LF terminator, as bytes to send.
    pub fn to_line(&self) -> Vec<u8> {
        let mut s = String::with_capacity(20);
        self.write(&mut s);
        s.push('\n');
        s.into_bytes()
    }

    /// Parses a request line (terminator removed). Also reads a reply's echo, where the MD/MS
    /// scan count field holds the remaining scans.
    pub fn parse(line: &[u8]) -> Result<Parsed<'_>, RequestError> {
        let (body, user) = match line.iter().position(|&b| b == b';') {
            Some(i) => (&line[..i], &line[i + 1..]),
            None => (line, &line[line.len()..]),
        };
        if user.len() > 16 {
            return Err(RequestError::UserStringTooLong);
        }
        if !user.iter().all(|&c| valid_user_char(c)) {
            return Err(RequestError::UserStringChar);
        }
        let request = Self::parse_body(body)?;
        Ok(Parsed { request, user })
    }

    fn parse_body(body: &[u8]) -> Result<Request, RequestError> {
        if body == b"SCIP2.0" {
            return Ok(Request::Scip20);
        }
        let (cmd, params) = match body {
            [a, b, rest @ ..] => ([*a, *b], rest),
            _ => return Err(RequestError::Undefined),
        };
        let no_params = |r: Request| if params.is_empty() { Ok(r) } else { Err(RequestError::Parameters) };
        match &cmd {
            b"VV" => no_params(Request::Version),
            b"PP" => no_params(Request::Params),
            b"II" => no_params(Request::Info),
            b"BM" => no_params(Request::LaserOn),
            b"QT" => no_params(Request::Quit),
            b"RS" => no_params(Request::Reset),
            b"TM" => match params {
                b"0" => Ok(Request::Time(TimeControl::Enter)),
                b"1" => Ok(Request::Time(TimeControl::Read)),
                b"2" => Ok(Request::Time(TimeControl::Leave)),
                [_] => Err(RequestError::Field(1)),
                _ => Err(RequestError::Parameters),
            },
            b"GD" | b"GS" | b"MD" | b"MS" => {
                let encoding = if cmd[1] == b'D' { Encoding::Three } else { Encoding::Two };
                let measure = cmd[0] == b'M';
                if params.len() != if measure { 13 } else { 10 } {
                    return Err(RequestError::Parameters);
                }
                let start = digits(&params[0..4], 1)? as u16;
                let end = digits(&params[4..8], 2)? as u16;
                let cluster = digits(&params[8..10], 3)? as u8;
                let range = StepRange { start, end, cluster };
                if measure {
                    let skip = digits(&params[10..11], 6)? as u8;
                    let scans = digits(&params[11..13], 7)? as u8;
                    Ok(Request::Measure { encoding, range, skip, scans })
                } else {
                    Ok(Request::Get { encoding, range })
                }
            }
            b"SS" if params.len() == 6 => Ok(Request::BitRate(digits(params, 1)?)),
            b"CR" if params.len() == 2 => Ok(Request::MotorSpeed(digits(params, 1)? as u8)),
            b"HS" if params.len() == 1 => Ok(Request::Sensitivity(digits(params, 1)? as u8)),
            b"SS" | b"CR" | b"HS" => Err(RequestError::Parameters),
            _ => Err(RequestError::Undefined),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_round_trip() {
        let md = Request::Measure { encoding: Encoding::Three, range: StepRange { start: 44, end: 725, cluster: 1 }, skip: 0, scans: 0 };
        assert_eq!(md.to_line(), b"MD0044072501000\n");
        assert_eq!(Request::parse(b"MD0044072501000").map(|p| p.request), Ok(md));
        let gd = Request::Get { encoding: Encoding::Three, range: StepRange { start: 44, end: 725, cluster: 1 } };
        assert_eq!(gd.to_line(), b"GD0044072501\n");
        assert_eq!(gd.command(), *b"GD");
        for r in [Request::Scip20, Request::Version, Request::Params, Request::Quit, Request::Time(TimeControl::Read), Request::BitRate(115_200)] {
            let line = r.to_line();
            assert_eq!(Request::parse(&line[..line.len() - 1]).map(|p| p.request), Ok(r));
        }
    }

    #[test]
    fn bad_requests_map_to_sensor_statuses() {
        let status = |l: &[u8]| Request::parse(l).map(|_| ()).map_err(|e| e.status());
        assert_eq!(status(b"XX"), Err(Status::Code(*b"0E")));
        assert_eq!(status(b"GD00440725"), Err(Status::Code(*b"0C")));
        assert_eq!(status(b"GDa044072501"), Err(Status::Code(*b"01")));
        assert_eq!(status(b"GD00440x2501"), Err(Status::Code(*b"02")));
        assert_eq!(status(b"MD00440725010x0"), Err(Status::Code(*b"07")));
        assert_eq!(status(b"MD0044072501x00"), Err(Status::Code(*b"06")));
        assert_eq!(status(b"TM5"), Err(Status::Code(*b"01")));
        assert_eq!(status(b"QT;01234567890123456"), Err(Status::Code(*b"0G")));
        assert_eq!(status(b"QT;a-b"), Err(Status::Code(*b"0H")));
        assert_eq!(Request::parse(b"QT;id.1").map(|p| p.user), Ok(&b"id.1"[..]));
        assert_eq!(StepRange { start: 44, end: 725, cluster: 0 }.values(), 682);
        assert_eq!(StepRange { start: 44, end: 725, cluster: 3 }.values(), 228);
        assert_eq!(StepRange { start: 5, end: 4, cluster: 1 }.values(), 0);
    }
}
