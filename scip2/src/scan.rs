//! Scan data: values cut into 64-character blocks, each line with its sum (scip2.md §1, §6).
//! One value may be split across two lines; the decoder carries the split characters over.

use crate::encoding::{checksum, decode, encode_into, Encoding};
use crate::status::Status;

/// Payload characters of a full data line.
pub const LINE_PAYLOAD: usize = 64;
/// Most values one scan reply may carry (the URG-04LX has 769 steps; room for larger Hokuyos).
pub const MAX_VALUES: usize = 1440;

/// A data line or a whole scan does not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ScanError {
    /// A line's sum does not match.
    #[error("data line {line}: checksum mismatch")]
    Checksum {
        /// 0-based data line.
        line: usize,
    },
    /// A line is empty, too long, or follows a short line.
    #[error("data line {line}: {reason}")]
    Line {
        /// 0-based data line.
        line: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A character outside the alphabet.
    #[error("data line {line}: byte 0x{byte:02x} is not a SCIP character")]
    Char {
        /// 0-based data line.
        line: usize,
        /// The byte.
        byte: u8,
    },
    /// The scan carries more or fewer values than its echo asks for.
    #[error("scan has {got} values ({rest} characters left over), expected {expected}")]
    Count {
        /// Values decoded.
        got: usize,
        /// Characters of a split value left over.
        rest: usize,
        /// Values expected from the echo.
        expected: usize,
    },
}

/// Appends the 4-character timestamp line (24-bit ms, sum, LF).
pub fn write_timestamp_line(timestamp_ms: u32, out: &mut Vec<u8>) {
    let start = out.len();
    encode_into(timestamp_ms & 0x00FF_FFFF, 4, out);
    let sum = checksum(&out[start..]);
    out.push(sum);
    out.push(b'\n');
}

/// Appends `values` as data lines: 64-character blocks, the last shorter, each with sum and LF.
pub fn write_data_lines(values: &[u32], encoding: Encoding, out: &mut Vec<u8>) {
    let width = encoding.chars();
    out.reserve(values.len() * width + values.len() * width / LINE_PAYLOAD * 2 + 2);
    let mut line_start = out.len();
    for &v in values {
        encode_into(v, width, out);
        while out.len() - line_start >= LINE_PAYLOAD {
            // A value split across the boundary: cut after 64 chars, carry the rest to the next line.
            let cut = line_start + LINE_PAYLOAD;
            let spill: [u8; 3] = {
                let mut s = [0u8; 3];
                let n = out.len() - cut;
                s[..n].copy_from_slice(&out[cut..]);
                s
            };
            let n = out.len() - cut;
            out.truncate(cut);
            let sum = checksum(&out[line_start..cut]);
            out.push(sum);
            out.push(b'\n');
            line_start = out.len();
            out.extend_from_slice(&spill[..n]);
        }
    }
    if out.len() > line_start {
        let sum = checksum(&out[line_start..]);
        out.push(sum);
        out.push(b'\n');
    }
}

/// Appends a whole scan reply: echo, status, timestamp, data lines, empty line.
pub fn write_scan_reply(echo: &[u8], status: Status, timestamp_ms: u32, values: &[u32], encoding: Encoding, out: &mut Vec<u8>) {
    out.extend_from_slice(echo);
    out.push(b'\n');
    status.write_line(out);
    write_timestamp_line(timestamp_ms, out);
    write_data_lines(values, encoding, out);
    out.push(b'\n');
}

/// Decodes data lines one at a time into values (no allocation after construction).
#[derive(Debug, Clone)]
pub struct ScanDecoder {
    encoding: Encoding,
    expected: usize,
    carry: [u8; 3],
    carry_len: usize,
    lines: usize,
    last_was_short: bool,
    values: Vec<u32>,
}

impl Default for ScanDecoder {
    fn default() -> Self {
        ScanDecoder::new()
    }
}

impl ScanDecoder {
    /// A decoder with room for [`MAX_VALUES`].
    pub fn new() -> ScanDecoder {
        ScanDecoder {
            encoding: Encoding::Three,
            expected: 0,
            carry: [0; 3],
            carry_len: 0,
            lines: 0,
            last_was_short: false,
            values: Vec::with_capacity(MAX_VALUES),
        }
    }

    /// Starts a scan of `expected` values (at most [`MAX_VALUES`]).
    pub fn start(&mut self, encoding: Encoding, expected: usize) {
        self.encoding = encoding;
        self.expected = expected.min(MAX_VALUES);
        self.carry_len = 0;
        self.lines = 0;
        self.last_was_short = false;
        self.values.clear();
    }

    /// Adds one data line (payload + sum, no terminator).
    pub fn push_line(&mut self, line: &[u8]) -> Result<(), ScanError> {
        let index = self.lines;
        self.lines += 1;
        let Some((&sum, payload)) = line.split_last() else {
            return Err(ScanError::Line { line: index, reason: "empty data line" });
        };
        if payload.is_empty() || payload.len() > LINE_PAYLOAD {
            return Err(ScanError::Line { line: index, reason: "data line is not 1..=64 characters + sum" });
        }
        if self.last_was_short {
            return Err(ScanError::Line { line: index, reason: "data line after a short (last) line" });
        }
        if checksum(payload) != sum {
            return Err(ScanError::Checksum { line: index });
        }
        self.last_was_short = payload.len() < LINE_PAYLOAD;
        let width = self.encoding.chars();
        for &byte in payload {
            self.carry[self.carry_len] = byte;
            self.carry_len += 1;
            if self.carry_len == width {
                self.carry_len = 0;
                let value = decode(&self.carry[..width]).map_err(|_| ScanError::Char { line: index, byte })?;
                if self.values.len() >= self.expected {
                    return Err(ScanError::Count { got: self.values.len() + 1, rest: 0, expected: self.expected });
                }
                self.values.push(value);
            }
        }
        Ok(())
    }

    /// Ends the scan: the values, when exactly as many as expected arrived.
    pub fn finish(&self) -> Result<&[u32], ScanError> {
        if self.values.len() != self.expected || self.carry_len != 0 {
            return Err(ScanError::Count { got: self.values.len(), rest: self.carry_len, expected: self.expected });
        }
        Ok(&self.values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_reply_of_scip2_md_section_6() {
        let values: Vec<u32> = (1000..=1681).collect();
        let mut out = Vec::new();
        write_scan_reply(b"GD0044072500", Status::OK, 1_234_567, &values, Encoding::Three, &mut out);
        assert_eq!(out.len(), 2134);
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.split('\n').collect();
        assert_eq!(lines[2], "4]J7B");
        assert_eq!(lines[3], "0?X0?Y0?Z0?[0?\\0?]0?^0?_0?`0?a0?b0?c0?d0?e0?f0?g0?h0?i0?j0?k0?l0E");
        assert_eq!(lines[4], "?m0?n0?o0@00@10@20@30@40@50@60@70@80@90@:0@;0@<0@=0@>0@?0@@0@A0@`");
        assert_eq!(lines[34], "Im0In0Io0J00J10J20J30J40J50J60J70J80J90J:0J;0J<0J=0J>0J?0J@0JAB");
        let mut dec = ScanDecoder::new();
        dec.start(Encoding::Three, values.len());
        for line in &lines[3..35] {
            dec.push_line(line.as_bytes()).unwrap();
        }
        assert_eq!(dec.finish().unwrap(), &values[..]);
    }

    #[test]
    fn decoder_rejects_bad_lines() {
        let mut dec = ScanDecoder::new();
        dec.start(Encoding::Two, 2);
        assert_eq!(dec.push_line(b"CBCB0"), Err(ScanError::Checksum { line: 0 }));
        dec.start(Encoding::Two, 2);
        let line = [b'C', b'B', checksum(b"CB")];
        assert!(dec.push_line(&line).is_ok());
        assert!(matches!(dec.finish(), Err(ScanError::Count { got: 1, .. })));
        assert!(matches!(dec.push_line(&line), Err(ScanError::Line { .. })));
    }
}
