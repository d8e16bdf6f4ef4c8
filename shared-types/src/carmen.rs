//! CARMEN log files (`.clf`): the lines the localisation benchmarks and the lidar emulator use.
//!
//! - `ODOM x y theta tv rv accel ipc_ts host logger_ts`
//! - `TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc_ts host logger_ts`
//! - `RAWLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1…r_n
//!   n_remissions rem_1…rem_m ipc_ts host logger_ts`
//! - `FLASER n r_1…r_n x y theta odom_x odom_y odom_theta ipc_ts host logger_ts`
//!
//! A log may be gzip-compressed (`.clf.gz`, recognised by its magic bytes, not its name): the
//! repository keeps its real log that way, and map building reads compressed logs as they are
//! distributed. Other message types and `#` comments are skipped. Ranges are metres; values below 0.020 m are
//! the URG's error codes (0.007 m = code 7) and are kept as recorded.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::Pose2;

/// A laser scan from `RAWLASER1` or `FLASER`.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScan {
    /// Angle of the first beam in the laser frame (rad). `FLASER` carries none: −π/2.
    pub start_angle: f64,
    /// Angle between beams (rad). `FLASER`: π / (n − 1).
    pub angle_increment: f64,
    /// Maximum range (m); `FLASER`: 0 (not given).
    pub max_range: f64,
    /// Ranges (m), in beam order.
    pub ranges: Vec<f64>,
    /// `FLASER`'s laser pose and odometry pose, when given.
    pub poses: Option<(Pose2, Pose2)>,
    /// The log's ipc timestamp (s).
    pub timestamp: f64,
}

/// One message of a log.
#[derive(Debug, Clone, PartialEq)]
pub enum Entry {
    /// Wheel odometry.
    Odom {
        /// Odometry pose.
        pose: Pose2,
        /// Translational and rotational velocity.
        velocity: (f64, f64),
        /// ipc timestamp (s).
        timestamp: f64,
    },
    /// Ground truth (simulated logs).
    TruePos {
        /// True pose.
        truth: Pose2,
        /// Odometry pose at the same time.
        odom: Pose2,
        /// ipc timestamp (s).
        timestamp: f64,
    },
    /// A laser scan.
    Laser(LaserScan),
}

/// A line that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: {reason}", file.display())]
pub struct CarmenError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// The first two bytes of every gzip member (RFC 1952 §2.3.1).
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Reads every supported message of a log (plain or gzip-compressed), in order.
pub fn read_log(path: &Path) -> Result<Vec<Entry>, CarmenError> {
    let fail = |reason: String| CarmenError { file: path.to_path_buf(), line: 0, reason };
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    let text = if bytes.starts_with(&GZIP_MAGIC) {
        use std::io::Read as _;
        let mut text = String::new();
        // MultiGzDecoder: `cat a.gz b.gz` is a valid gzip file and a valid log.
        flate2::read::MultiGzDecoder::new(bytes.as_slice())
            .read_to_string(&mut text)
            .map_err(|e| fail(format!("cannot decompress (gzip): {e}")))?;
        text
    } else {
        String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8 text: {e}")))?
    };
    parse_log(&text).map_err(|(line, reason)| CarmenError { file: path.to_path_buf(), line, reason })
}

/// Each laser scan of `entries` with the newest `TRUEPOS` before it (`None` before the first):
/// how simulated datasets (`sim dataset`) pair a scan with its true pose.
pub fn scans_with_truth(entries: Vec<Entry>) -> Vec<(LaserScan, Option<Pose2>)> {
    let mut truth = None;
    let mut out = Vec::new();
    for entry in entries {
        match entry {
            Entry::TruePos { truth: t, .. } => truth = Some(t),
            Entry::Laser(scan) => out.push((scan, truth)),
            Entry::Odom { .. } => {}
        }
    }
    out
}

/// Parses log text; errors carry the 1-based line.
pub fn parse_log(text: &str) -> Result<Vec<Entry>, (usize, String)> {
    let mut entries = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(entry) = parse_line(line).map_err(|reason| (i + 1, reason))? {
            entries.push(entry);
        }
    }
    Ok(entries)
}

struct Fields<'a> {
    tokens: std::str::SplitWhitespace<'a>,
    kind: &'a str,
    index: usize,
}

impl<'a> Fields<'a> {
    fn text(&mut self, what: &str) -> Result<&'a str, String> {
        self.index += 1;
        self.tokens.next().ok_or_else(|| format!("{}: line ends before field {} ({what})", self.kind, self.index))
    }

    fn number(&mut self, what: &str) -> Result<f64, String> {
        let token = self.text(what)?;
        let value: f64 = token.parse().map_err(|_| format!("{}: field {} ({what}) is not a number: `{token}`", self.kind, self.index))?;
        if !value.is_finite() {
            return Err(format!("{}: field {} ({what}) is not finite: `{token}`", self.kind, self.index));
        }
        Ok(value)
    }

    fn count(&mut self, what: &str, max: usize) -> Result<usize, String> {
        let token = self.text(what)?;
        let n: usize = token.parse().map_err(|_| format!("{}: field {} ({what}) is not a count: `{token}`", self.kind, self.index))?;
        if n > max {
            return Err(format!("{}: field {} ({what}) = {n} exceeds {max}", self.kind, self.index));
        }
        Ok(n)
    }

    fn pose(&mut self, what: &str) -> Result<Pose2, String> {
        Ok(Pose2::new(self.number(what)?, self.number(what)?, self.number(what)?))
    }

    /// ipc_ts, host and logger_ts close every line.
    fn trailer(&mut self) -> Result<f64, String> {
        let ipc = self.number("ipc_ts")?;
        self.text("host")?;
        self.number("logger_ts")?;
        if let Some(extra) = self.tokens.next() {
            return Err(format!("{}: unexpected field after logger_ts: `{extra}`", self.kind));
        }
        Ok(ipc)
    }
}

const MAX_BEAMS: usize = 100_000;

pub(crate) fn parse_line(line: &str) -> Result<Option<Entry>, String> {
    let mut tokens = line.split_whitespace();
    let Some(kind) = tokens.next() else { return Ok(None) };
    let mut f = Fields { tokens, kind, index: 0 };
    let entry = match kind {
        "ODOM" => {
            let pose = f.pose("x y theta")?;
            let velocity = (f.number("tv")?, f.number("rv")?);
            f.number("accel")?;
            Entry::Odom { pose, velocity, timestamp: f.trailer()? }
        }
        "TRUEPOS" => {
            let truth = f.pose("true pose")?;
            let odom = f.pose("odometry pose")?;
            Entry::TruePos { truth, odom, timestamp: f.trailer()? }
        }
        "RAWLASER1" | "RAWLASER2" | "RAWLASER3" | "RAWLASER4" => {
            f.number("laser type")?;
            let start_angle = f.number("start_angle")?;
            f.number("fov")?;
            let angle_increment = f.number("resolution")?;
            let max_range = f.number("max_range")?;
            f.number("accuracy")?;
            f.number("remission_mode")?;
            let n = f.count("number of ranges", MAX_BEAMS)?;
            let ranges = (0..n).map(|_| f.number("range")).collect::<Result<Vec<_>, _>>()?;
            let m = f.count("number of remissions", MAX_BEAMS)?;
            for _ in 0..m {
                f.number("remission")?;
            }
            let timestamp = f.trailer()?;
            Entry::Laser(LaserScan { start_angle, angle_increment, max_range, ranges, poses: None, timestamp })
        }
        "FLASER" | "RLASER" => {
            let n = f.count("number of ranges", MAX_BEAMS)?;
            let ranges = (0..n).map(|_| f.number("range")).collect::<Result<Vec<_>, _>>()?;
            let laser = f.pose("laser pose")?;
            let odom = f.pose("odometry pose")?;
            let timestamp = f.trailer()?;
            let angle_increment = if n > 1 { std::f64::consts::PI / (n - 1) as f64 } else { 0.0 };
            Entry::Laser(LaserScan {
                start_angle: -std::f64::consts::FRAC_PI_2,
                angle_increment,
                max_range: 0.0,
                ranges,
                poses: Some((laser, odom)),
                timestamp,
            })
        }
        _ => return Ok(None),
    };
    Ok(Some(entry))
}

/// Writes log lines (for `sim dataset`): `ODOM`, `TRUEPOS` and `RAWLASER1`.
#[derive(Debug, Default)]
pub struct LogWriter {
    text: String,
}

impl LogWriter {
    /// A writer with the format's comment header.
    pub fn new(comment: &str) -> LogWriter {
        let mut text = String::new();
        for line in comment.lines() {
            let _ = writeln!(text, "# {line}");
        }
        LogWriter { text }
    }

    /// An `ODOM` line.
    pub fn odom(&mut self, pose: Pose2, timestamp: f64) {
        let _ = writeln!(self.text, "ODOM {:.6} {:.6} {:.6} 0.000000 0.000000 0 {timestamp:.6} sim {timestamp:.6}", pose.x, pose.y, pose.theta);
    }

    /// A `TRUEPOS` line.
    pub fn truepos(&mut self, truth: Pose2, odom: Pose2, timestamp: f64) {
        let _ = writeln!(
            self.text,
            "TRUEPOS {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {timestamp:.6} sim {timestamp:.6}",
            truth.x, truth.y, truth.theta, odom.x, odom.y, odom.theta
        );
    }

    /// A `RAWLASER1` line with no remissions.
    pub fn rawlaser(&mut self, scan: &LaserScan) {
        let fov = scan.angle_increment * scan.ranges.len().saturating_sub(1) as f64;
        let _ = write!(
            self.text,
            "RAWLASER1 0 {:.6} {:.6} {:.8} {:.3} 0.030 0 {}",
            scan.start_angle, fov, scan.angle_increment, scan.max_range, scan.ranges.len()
        );
        for r in &scan.ranges {
            let _ = write!(self.text, " {r:.3}");
        }
        let _ = writeln!(self.text, " 0 {:.6} sim {:.6}", scan.timestamp, scan.timestamp);
    }

    /// The log text.
    pub fn finish(self) -> String {
        self.text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_scan_takes_the_newest_truth_before_it() {
        let laser = "RAWLASER1 0 -2.0 4.0 0.1 5.6 0.03 0 3 1.0 0.007 2.5 0 12 h 12\n";
        let text = format!("{laser}TRUEPOS 1 2 3 4 5 6 11 h 11\nODOM 9 9 0 0 0 0 11.5 h 11.5\n{laser}TRUEPOS 7 8 0.5 4 5 6 13 h 13\n{laser}");
        let truths: Vec<Option<Pose2>> = scans_with_truth(parse_log(&text).unwrap()).into_iter().map(|(_, t)| t).collect();
        assert_eq!(truths, vec![None, Some(Pose2::new(1.0, 2.0, 3.0)), Some(Pose2::new(7.0, 8.0, 0.5))]);
    }

    #[test]
    fn reads_each_kind() {
        let text = "# c\nODOM 1 2 0.5 0.1 0.2 0 10.0 h 10.0\nTRUEPOS 1 2 3 4 5 6 11 h 11\n\
                    RAWLASER1 0 -2.0 4.0 0.1 5.6 0.03 0 3 1.0 0.007 2.5 0 12 h 12\n\
                    FLASER 2 1.0 2.0 0 0 0 1 1 1 13 h 13\nPARAM x y\n";
        let entries = parse_log(text).unwrap();
        assert_eq!(entries.len(), 4);
        assert!(matches!(entries[0], Entry::Odom { pose, .. } if pose == Pose2::new(1.0, 2.0, 0.5)));
        let Entry::Laser(scan) = &entries[2] else { panic!("not a scan") };
        assert_eq!(scan.ranges, vec![1.0, 0.007, 2.5]);
        assert_eq!(scan.timestamp, 12.0);
        let Entry::Laser(flaser) = &entries[3] else { panic!("not a scan") };
        assert_eq!(flaser.poses.map(|p| p.1), Some(Pose2::new(1.0, 1.0, 1.0)));
    }

    #[test]
    fn bad_lines_name_line_and_field() {
        let (line, reason) = parse_log("ODOM 1 2\n").unwrap_err();
        assert_eq!(line, 1);
        assert!(reason.contains("ODOM") && reason.contains("line ends"), "{reason}");
        let (line, reason) = parse_log("\nRAWLASER1 0 -2 4 0.1 5.6 0.03 0 2 1.0 x 0 1 h 1\n").unwrap_err();
        assert_eq!(line, 2);
        assert!(reason.contains("not a number: `x`"), "{reason}");
        let (_, reason) = parse_log("ODOM 1 2 nan 0 0 0 1 h 1\n").unwrap_err();
        assert!(reason.contains("not finite"), "{reason}");
        let (_, reason) = parse_log("ODOM 1 2 3 0 0 0 1 h 1 extra\n").unwrap_err();
        assert!(reason.contains("unexpected field"), "{reason}");
    }

    #[test]
    fn writer_round_trips() {
        let mut w = LogWriter::new("test");
        w.odom(Pose2::new(1.0, 2.0, 0.25), 1.0);
        w.truepos(Pose2::new(1.0, 2.0, 0.25), Pose2::new(1.0, 2.0, 0.25), 1.0);
        let scan = LaserScan { start_angle: -2.0, angle_increment: 0.01, max_range: 5.6, ranges: vec![1.0, 0.007, 2.0], poses: None, timestamp: 1.0 };
        w.rawlaser(&scan);
        let entries = parse_log(&w.finish()).unwrap();
        assert_eq!(entries.len(), 3);
        assert_eq!(entries[2], Entry::Laser(scan));
    }

    #[test]
    fn short_and_oversized_scans_are_errors() {
        let (line, reason) = parse_log("ODOM 0 0 0 0 0 0 1 h 1\nRAWLASER1 0 -2 4 0.1 5.6 0.03 0 3 1.0 2.0\n").unwrap_err();
        assert_eq!(line, 2);
        assert!(reason.starts_with("RAWLASER1: line ends before field 11 (range)"), "{reason}");
        let (_, reason) = parse_log("FLASER 100001 1.0\n").unwrap_err();
        assert!(reason.contains("exceeds 100000"), "{reason}");
        let (_, reason) = parse_log("FLASER -3 1.0\n").unwrap_err();
        assert!(reason.contains("not a count: `-3`"), "{reason}");
        let (_, reason) = parse_log("TRUEPOS 1 2 3 4 5 6 7 h\n").unwrap_err();
        assert!(reason.contains("logger_ts"), "{reason}");
    }

    #[test]
    fn file_errors_name_the_file_and_line() {
        let missing = Path::new("/nonexistent/log.clf");
        let err = read_log(missing).unwrap_err();
        assert_eq!((err.file.as_path(), err.line), (missing, 0));
        assert!(err.to_string().starts_with("/nonexistent/log.clf:0: cannot read"), "{err}");
        let dir = std::env::temp_dir().join(format!("carmen-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.clf");
        std::fs::write(&file, "# header\nODOM 0 0 0 0 0 0 1 h 1\nODOM 0 0 zero 0 0 0 1 h 1\n").unwrap();
        let err = read_log(&file).unwrap_err();
        assert_eq!(err.line, 3);
        assert_eq!(err.to_string(), format!("{}:3: ODOM: field 3 (x y theta) is not a number: `zero`", file.display()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn gzip_logs_read_like_plain_ones_and_a_truncated_one_is_an_error() {
        use std::io::Write as _;
        let text = "# header\nODOM 1 2 0.5 0 0 0 1 h 1\nODOM 3 4 0.25 0 0 0 2 h 2\n";
        let dir = tempfile::tempdir().unwrap();
        let (plain, gz, cut) = (dir.path().join("a.clf"), dir.path().join("a.clf.gz"), dir.path().join("cut.clf.gz"));
        std::fs::write(&plain, text).unwrap();
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        encoder.write_all(text.as_bytes()).unwrap();
        let bytes = encoder.finish().unwrap();
        std::fs::write(&gz, &bytes).unwrap();
        assert_eq!(read_log(&gz).unwrap(), read_log(&plain).unwrap());
        assert_eq!(read_log(&gz).unwrap().len(), 2);
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_log(&cut).unwrap_err();
        assert!(err.to_string().starts_with(&format!("{}:0: cannot decompress (gzip)", cut.display())), "{err}");
    }

    #[test]
    fn flaser_gets_a_half_circle_and_blank_lines_are_skipped() {
        assert_eq!(parse_log("\n   \nFLASER 181 1.0\n").unwrap_err().0, 3, "a truncated FLASER is an error");
        let mut text = String::from("FLASER 181");
        for _ in 0..181 {
            text.push_str(" 1.5");
        }
        text.push_str(" 0 0 0 0 0 0 5 h 5\n\n");
        let entries = parse_log(&text).unwrap();
        let Entry::Laser(scan) = &entries[0] else { panic!("not a scan") };
        assert_eq!(scan.ranges.len(), 181);
        assert_eq!(scan.start_angle, -std::f64::consts::FRAC_PI_2);
        assert!((scan.angle_increment - std::f64::consts::PI / 180.0).abs() < 1e-15);
    }
}
