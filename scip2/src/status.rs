//! Reply status codes and what they mean (scip2.md §3, Spec §9).

use crate::encoding::checksum;

/// The status of a reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// A two-character SCIP 2.0 status (its sum was checked when parsed).
    Code([u8; 2]),
    /// A one-character status without sum: the `SCIP2.0` reply's `0`, or a SCIP 1.1 status
    /// (urg_library reads a 1-char status line as SCIP 1.1, scip2.md §5).
    Single(u8),
}

/// A status line is not `SS` + sum or a single character.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StatusError {
    /// The checksum character does not match.
    #[error("status line checksum mismatch (expected {expected:?}, got {got:?})")]
    Checksum {
        /// Computed sum.
        expected: char,
        /// Received sum.
        got: char,
    },
    /// Neither 1 nor 3 characters.
    #[error("status line has {0} characters (1 or 3 expected)")]
    Length(usize),
}

impl Status {
    /// `00`: command received and done.
    pub const OK: Status = Status::Code(*b"00");
    /// `99`: scan data follows (MD/MS).
    pub const SCAN_DATA: Status = Status::Code(*b"99");

    /// Parses a status line (without terminator).
    pub fn parse(line: &[u8]) -> Result<Status, StatusError> {
        match *line {
            [c] => Ok(Status::Single(c)),
            [a, b, sum] => {
                let expected = checksum(&[a, b]);
                if expected == sum {
                    Ok(Status::Code([a, b]))
                } else {
                    Err(StatusError::Checksum { expected: char::from(expected), got: char::from(sum) })
                }
            }
            _ => Err(StatusError::Length(line.len())),
        }
    }

    /// Appends the status line (with its sum for two-character codes) and LF.
    pub fn write_line(self, out: &mut Vec<u8>) {
        match self {
            Status::Code(code) => {
                out.extend_from_slice(&code);
                out.push(checksum(&code));
            }
            Status::Single(c) => out.push(c),
        }
        out.push(b'\n');
    }

    /// `00` (or the `SCIP2.0` reply's single `0`).
    pub fn is_ok(self) -> bool {
        matches!(self, Status::Code([b'0', b'0']) | Status::Single(b'0'))
    }

    /// The code as text, for messages.
    pub fn as_text(self) -> String {
        match self {
            Status::Code(c) => String::from_utf8_lossy(&c).into_owned(),
            Status::Single(c) => char::from(c).to_string(),
        }
    }

    /// What the status means for a reply to `command` (the two command letters).
    pub fn meaning(self, command: [u8; 2]) -> &'static str {
        let code = match self {
            Status::Single(b'0') => return "switched to SCIP 2.0",
            Status::Single(b'E') => return "error (SCIP 1.1 reply: the sensor is in SCIP 1.1 mode)",
            Status::Single(_) => return "unknown single-character status",
            Status::Code(code) => code,
        };
        match &code {
            b"00" => return "ok",
            b"99" => return "scan data follows",
            b"0A" => return "cannot build the reply",
            b"0B" => return "buffer shortage or command repeated",
            b"0C" => return "too few parameters",
            b"0D" => return "undefined command (1)",
            b"0E" => return "undefined command (2), or refused in time-adjust mode",
            b"0F" => return "too few parameters (2)",
            b"0G" => return "user string longer than 16 characters",
            b"0H" => return "invalid character in user string",
            b"0I" => return "firmware-update mode",
            _ => {}
        }
        let number = match (code[0] as char).to_digit(10).zip((code[1] as char).to_digit(10)) {
            Some((a, b)) => a * 10 + b,
            None => return "unknown status",
        };
        match (&command, number) {
            (b"BM", 1) => "laser malfunction",
            (b"BM", 2) => "laser already on",
            (b"TM", 1) => "invalid control code",
            (b"TM", 2) => "already in time-adjust mode",
            (b"TM", 3) => "not in time-adjust mode (TM2)",
            (b"TM", 4) => "not in time-adjust mode (TM1)",
            (b"SS", 1) => "bit rate not numeric",
            (b"SS", 2) => "invalid bit rate",
            (b"SS", 3) => "already at that bit rate",
            (b"SS", 4) => "bit rate not supported",
            (b"GD" | b"GS" | b"MD" | b"MS", 1) => "start step not numeric",
            (b"GD" | b"GS" | b"MD" | b"MS", 2) => "end step not numeric",
            (b"GD" | b"GS" | b"MD" | b"MS", 3) => "cluster count not numeric",
            (b"GD" | b"GS" | b"MD" | b"MS", 4) => "end step out of range",
            (b"GD" | b"GS" | b"MD" | b"MS", 5) => "end step before start step",
            (b"MD" | b"MS", 6) => "scan interval not numeric",
            (b"MD" | b"MS", 7) => "scan count not numeric",
            (b"GD" | b"GS", 10) => "laser is off (send BM first)",
            (b"MD" | b"MS", 21..=49) => "stopped to verify an error",
            (b"GD" | b"GS" | b"MD" | b"MS", 50..=97) => "hardware fault",
            (b"MD" | b"MS", 98) => "resumed after the laser was confirmed normal",
            _ => "unknown status for this command",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_lines_of_scip2_md_verify() {
        for (line, code) in [(b"00P", *b"00"), (b"99b", *b"99"), (b"02R", *b"02"), (b"0Ee", *b"0E"), (b"10Q", *b"10"), (b"01Q", *b"01"), (b"04T", *b"04")] {
            assert_eq!(Status::parse(line), Ok(Status::Code(code)), "{:?}", std::str::from_utf8(line));
        }
        assert_eq!(Status::parse(b"0"), Ok(Status::Single(b'0')));
        assert!(matches!(Status::parse(b"00Q"), Err(StatusError::Checksum { .. })));
        assert_eq!(Status::parse(b"0000"), Err(StatusError::Length(4)));
        assert_eq!(Status::Code(*b"10").meaning(*b"GD"), "laser is off (send BM first)");
        assert_eq!(Status::Code(*b"02").meaning(*b"BM"), "laser already on");
        let mut out = Vec::new();
        Status::SCAN_DATA.write_line(&mut out);
        assert_eq!(out, b"99b\n");
    }
}
