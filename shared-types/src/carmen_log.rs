//! Whole CARMEN logs for map building: plain or gzipped, with `ROBOTLASER1` besides what
//! [`crate::carmen`] reads, and lenient: a bad line is counted and skipped (its number and reason
//! kept for the report), because real logs end truncated or carry a garbled line, and one bad line
//! must not cost a whole drive.
//!
//! `ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1…r_n
//! m rem_1…rem_m laser_x laser_y laser_θ robot_x robot_y robot_θ tv rv forward_safety
//! side_safety turn_axis ipc_ts host logger_ts`

use std::io::Read as _;
use std::path::{Path, PathBuf};

use crate::carmen::{parse_line, Entry, LaserScan};
use crate::Pose2;

/// A log that cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file cannot be opened or decompressed.
    #[error("{}: cannot read: {reason}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// The file is not text.
    #[error("{}: not a text log (invalid UTF-8 near byte {offset})", file.display())]
    NotText {
        /// The file.
        file: PathBuf,
        /// Byte offset of the first invalid sequence.
        offset: usize,
    },
}

/// A skipped line.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BadLine {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// A log read leniently.
#[derive(Debug, Clone, Default)]
pub struct Log {
    /// Every readable supported message, in file order.
    pub entries: Vec<Entry>,
    /// Lines that could not be read, in file order.
    pub bad_lines: Vec<BadLine>,
}

/// Reads a CARMEN log, gzipped (detected by its magic bytes, not its name) or plain.
pub fn read_log_lenient(path: &Path) -> Result<Log, LogError> {
    let read_err = |e: std::io::Error| LogError::Read { file: path.to_path_buf(), reason: e.to_string() };
    let raw = std::fs::read(path).map_err(read_err)?;
    let bytes = if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::with_capacity(raw.len() * 4);
        // A truncated gzip stream still yields the lines before the cut: keep them, report the cut.
        match flate2::read::MultiGzDecoder::new(raw.as_slice()).read_to_end(&mut out) {
            Ok(_) => out,
            Err(e) if !out.is_empty() => {
                let mut log = parse_text(&String::from_utf8_lossy(&out));
                let line = log.bad_lines.len() + count_lines(&out) + 1;
                log.bad_lines.push(BadLine { line, reason: format!("gzip stream ends early: {e}") });
                return Ok(log);
            }
            Err(e) => return Err(read_err(e)),
        }
    } else {
        raw
    };
    let text = String::from_utf8(bytes).map_err(|e| LogError::NotText { file: path.to_path_buf(), offset: e.utf8_error().valid_up_to() })?;
    Ok(parse_text(&text))
}

fn count_lines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

/// Parses log text leniently.
pub fn parse_text(text: &str) -> Log {
    let mut log = Log::default();
    for (i, line) in text.lines().enumerate() {
        let parsed = if line.starts_with("ROBOTLASER") { parse_robotlaser(line).map(Some) } else { parse_line(line) };
        match parsed {
            Ok(Some(entry)) => log.entries.push(entry),
            Ok(None) => {}
            Err(reason) => log.bad_lines.push(BadLine { line: i + 1, reason }),
        }
    }
    log
}

const MAX_BEAMS: usize = 100_000;

fn parse_robotlaser(line: &str) -> Result<Entry, String> {
    let tokens: Vec<&str> = line.split_whitespace().collect();
    let kind = tokens.first().copied().unwrap_or("ROBOTLASER1");
    let mut index = 0usize;
    let mut number = |what: &str| -> Result<f64, String> {
        index += 1;
        let token = tokens.get(index).ok_or_else(|| format!("{kind}: line ends before field {index} ({what})"))?;
        match token.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ if what == "host" => Ok(0.0),
            _ => Err(format!("{kind}: field {index} ({what}) is not a finite number: `{token}`")),
        }
    };
    number("laser type")?;
    let start_angle = number("start_angle")?;
    number("fov")?;
    let angle_increment = number("resolution")?;
    let max_range = number("max_range")?;
    number("accuracy")?;
    number("remission_mode")?;
    let n = number("number of ranges")?;
    if n < 0.0 || n.fract() != 0.0 || n as usize > MAX_BEAMS {
        return Err(format!("{kind}: bad number of ranges {n}"));
    }
    let ranges = (0..n as usize).map(|_| number("range")).collect::<Result<Vec<_>, _>>()?;
    let m = number("number of remissions")?;
    if m < 0.0 || m.fract() != 0.0 || m as usize > MAX_BEAMS {
        return Err(format!("{kind}: bad number of remissions {m}"));
    }
    for _ in 0..m as usize {
        number("remission")?;
    }
    let laser = Pose2::new(number("laser x")?, number("laser y")?, number("laser theta")?);
    let robot = Pose2::new(number("robot x")?, number("robot y")?, number("robot theta")?);
    for what in ["tv", "rv", "forward_safety_dist", "side_safety_dist", "turn_axis"] {
        number(what)?;
    }
    let timestamp = number("ipc_ts")?;
    number("host")?;
    number("logger_ts")?;
    if let Some(extra) = tokens.get(index + 1) {
        return Err(format!("{kind}: unexpected field after logger_ts: `{extra}`"));
    }
    Ok(Entry::Laser(LaserScan { start_angle, angle_increment, max_range, ranges, poses: Some((laser, robot)), timestamp }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robotlaser_and_bad_lines() {
        let text = "ROBOTLASER1 0 -1.5 3.0 1.0 20 0.01 0 3 1 2 3 0 1 2 0.1 0.9 2 0.1 0 0 0 0 0 7.5 h 7.5\n\
                    ODOM 1 2\nODOM 0 0 0 0 0 0 1 h 1\n";
        let log = parse_text(text);
        assert_eq!(log.entries.len(), 2);
        let Entry::Laser(scan) = &log.entries[0] else { panic!("not a scan") };
        assert_eq!(scan.ranges, vec![1.0, 2.0, 3.0]);
        assert_eq!(scan.timestamp, 7.5);
        assert_eq!(scan.poses, Some((Pose2::new(1.0, 2.0, 0.1), Pose2::new(0.9, 2.0, 0.1))));
        assert_eq!(log.bad_lines.len(), 1);
        assert_eq!(log.bad_lines[0].line, 2);
    }

    #[test]
    fn gzip_is_read_and_truncation_reported() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::new();
        for i in 0..2000 {
            text.push_str(&format!("ODOM {i} 0 0 0 0 0 {i} h {i}\n"));
        }
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        enc.write_all(text.as_bytes()).unwrap();
        let gz = enc.finish().unwrap();
        let file = dir.path().join("a.log");
        std::fs::write(&file, &gz).unwrap();
        let log = read_log_lenient(&file).unwrap();
        assert_eq!((log.entries.len(), log.bad_lines.len()), (2000, 0));
        std::fs::write(&file, &gz[..gz.len() / 2]).unwrap();
        let log = read_log_lenient(&file).unwrap();
        assert!(!log.entries.is_empty() && log.entries.len() < 2000);
        assert!(log.bad_lines.last().unwrap().reason.contains("gzip"));
    }
}
