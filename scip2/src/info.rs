//! `KEY:value;sum` lines of VV, PP and II (scip2.md §1, §3), and the sensor parameters of PP,
//! validated (AMIN ≤ AFRT ≤ AMAX, ARES > 0, DMIN < DMAX, SCAN > 0).

use crate::encoding::checksum;

/// A VV/PP/II line or reply is not as specified.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InfoError {
    /// Not `KEY:value;sum`.
    #[error("line {line:?} is not KEY:value;sum")]
    Format {
        /// The line (lossy text).
        line: String,
    },
    /// The sum does not match.
    #[error("line {line:?}: checksum mismatch")]
    Checksum {
        /// The line (lossy text).
        line: String,
    },
    /// A key the reply must carry is missing.
    #[error("{reply} reply has no {key} line")]
    Missing {
        /// VV or PP.
        reply: &'static str,
        /// The key.
        key: &'static str,
    },
    /// A value is not a number or out of range.
    #[error("{key}: {reason}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// Parses `KEY:value;sum`. The sum covers the text before `;`; like urg_library, a sum that also
/// covers the `;` is accepted.
pub fn parse_kv(line: &[u8]) -> Result<(&str, &str), InfoError> {
    let lossy = || String::from_utf8_lossy(line).into_owned();
    let (text, sum) = match line {
        [text @ .., b';', sum] => (text, *sum),
        _ => return Err(InfoError::Format { line: lossy() }),
    };
    let with_semicolon = checksum(&line[..line.len() - 1]);
    if checksum(text) != sum && with_semicolon != sum {
        return Err(InfoError::Checksum { line: lossy() });
    }
    let text = std::str::from_utf8(text).map_err(|_| InfoError::Format { line: lossy() })?;
    text.split_once(':').ok_or_else(|| InfoError::Format { line: lossy() })
}

/// Appends `KEY:value;sum` and LF.
pub fn write_kv(key: &str, value: &str, out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(key.as_bytes());
    out.push(b':');
    out.extend_from_slice(value.as_bytes());
    let sum = checksum(&out[start..]);
    out.push(b';');
    out.push(sum);
    out.push(b'\n');
}

fn find<'a>(pairs: &[(&'a str, &'a str)], reply: &'static str, key: &'static str) -> Result<&'a str, InfoError> {
    pairs.iter().find(|(k, _)| *k == key).map(|(_, v)| *v).ok_or(InfoError::Missing { reply, key })
}

fn parse_all(lines: &[Vec<u8>]) -> Result<Vec<(&str, &str)>, InfoError> {
    lines.iter().map(|l| parse_kv(l)).collect()
}

/// The `VV` reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VersionInfo {
    /// `VEND`.
    pub vendor: String,
    /// `PROD`.
    pub product: String,
    /// `FIRM`.
    pub firmware: String,
    /// `PROT`.
    pub protocol: String,
    /// `SERI`.
    pub serial: String,
}

impl VersionInfo {
    /// Parses the body lines of a VV reply.
    pub fn parse(lines: &[Vec<u8>]) -> Result<VersionInfo, InfoError> {
        let pairs = parse_all(lines)?;
        let get = |key| find(&pairs, "VV", key).map(str::to_owned);
        Ok(VersionInfo { vendor: get("VEND")?, product: get("PROD")?, firmware: get("FIRM")?, protocol: get("PROT")?, serial: get("SERI")? })
    }

    /// Appends the body lines.
    pub fn write(&self, out: &mut Vec<u8>) {
        write_kv("VEND", &self.vendor, out);
        write_kv("PROD", &self.product, out);
        write_kv("FIRM", &self.firmware, out);
        write_kv("PROT", &self.protocol, out);
        write_kv("SERI", &self.serial, out);
    }
}

/// The `PP` reply: the sensor's parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SensorParams {
    /// `MODL`.
    pub model: String,
    /// `DMIN`: shortest range (mm); smaller values are error codes.
    pub min_range_mm: u32,
    /// `DMAX`: longest range (mm).
    pub max_range_mm: u32,
    /// `ARES`: steps per full turn.
    pub angular_resolution: u32,
    /// `AMIN`: first measured step.
    pub first_step: u32,
    /// `AMAX`: last measured step.
    pub last_step: u32,
    /// `AFRT`: the step straight ahead.
    pub front_step: u32,
    /// `SCAN`: motor speed (rpm).
    pub scan_rpm: u32,
}

impl SensorParams {
    /// The URG-04LX / UG01 values (scip2.md §4).
    pub fn urg_04lx(model: &str) -> SensorParams {
        SensorParams {
            model: model.to_owned(),
            min_range_mm: 20,
            max_range_mm: 5600,
            angular_resolution: 1024,
            first_step: 44,
            last_step: 725,
            front_step: 384,
            scan_rpm: 600,
        }
    }

    /// Parses and validates the body lines of a PP reply.
    pub fn parse(lines: &[Vec<u8>]) -> Result<SensorParams, InfoError> {
        let pairs = parse_all(lines)?;
        let number = |key: &'static str| -> Result<u32, InfoError> {
            let text = find(&pairs, "PP", key)?;
            // Some models append units or comments after the number (e.g. `SCAN:600[rpm]`).
            let digits: &str = &text[..text.bytes().take_while(u8::is_ascii_digit).count()];
            digits.parse().map_err(|_| InfoError::Invalid { key, reason: format!("`{text}` is not a number") })
        };
        let params = SensorParams {
            model: find(&pairs, "PP", "MODL")?.to_owned(),
            min_range_mm: number("DMIN")?,
            max_range_mm: number("DMAX")?,
            angular_resolution: number("ARES")?,
            first_step: number("AMIN")?,
            last_step: number("AMAX")?,
            front_step: number("AFRT")?,
            scan_rpm: number("SCAN")?,
        };
        params.validate()?;
        Ok(params)
    }

    /// Checks the parameters are consistent.
    pub fn validate(&self) -> Result<(), InfoError> {
        let invalid = |key, reason: String| Err(InfoError::Invalid { key, reason });
        if self.angular_resolution == 0 {
            return invalid("ARES", "must be > 0".into());
        }
        if self.min_range_mm >= self.max_range_mm {
            return invalid("DMIN", format!("{} is not below DMAX {}", self.min_range_mm, self.max_range_mm));
        }
        if !(self.first_step <= self.front_step && self.front_step <= self.last_step) {
            return invalid("AFRT", format!("needs AMIN ≤ AFRT ≤ AMAX, got {} ≤ {} ≤ {}", self.first_step, self.front_step, self.last_step));
        }
        if self.last_step >= self.angular_resolution {
            return invalid("AMAX", format!("{} is not below ARES {}", self.last_step, self.angular_resolution));
        }
        if self.scan_rpm == 0 {
            return invalid("SCAN", "must be > 0".into());
        }
        Ok(())
    }

    /// Time of one scan (s).
    pub fn scan_period_s(&self) -> f64 {
        60.0 / f64::from(self.scan_rpm.max(1))
    }

    /// Time between two steps (s): 60 / (rpm · ARES), 97.66 µs on the URG-04LX (scip2.md §4).
    pub fn step_period_s(&self) -> f64 {
        self.scan_period_s() / f64::from(self.angular_resolution.max(1))
    }

    /// Appends the body lines.
    pub fn write(&self, out: &mut Vec<u8>) {
        write_kv("MODL", &self.model, out);
        write_kv("DMIN", &self.min_range_mm.to_string(), out);
        write_kv("DMAX", &self.max_range_mm.to_string(), out);
        write_kv("ARES", &self.angular_resolution.to_string(), out);
        write_kv("AMIN", &self.first_step.to_string(), out);
        write_kv("AMAX", &self.last_step.to_string(), out);
        write_kv("AFRT", &self.front_step.to_string(), out);
        write_kv("SCAN", &self.scan_rpm.to_string(), out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pp_of_the_urg_04lx_parses_and_round_trips() {
        let text = "MODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\nDMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e";
        let lines: Vec<Vec<u8>> = text.lines().map(|l| l.as_bytes().to_vec()).collect();
        let params = SensorParams::parse(&lines).unwrap();
        assert_eq!(params, SensorParams::urg_04lx("URG-04LX(Hokuyo Automatic Co.,Ltd.)"));
        let mut out = Vec::new();
        params.write(&mut out);
        assert_eq!(out, format!("{text}\n").into_bytes());
        assert!((params.step_period_s() - 97.65625e-6).abs() < 1e-12);
    }

    #[test]
    fn vv_of_the_ug01_parses() {
        let text = "VEND:Hokuyo Automatic Co.,Ltd.;[\nPROD:SOKUIKI Sensor URG-04LX-UG01(Simple-URG);[\nFIRM:3.4.03(17/Dec./2012);T\nPROT:SCIP 2.0;N\nSERI:H1510998;V";
        let lines: Vec<Vec<u8>> = text.lines().map(|l| l.as_bytes().to_vec()).collect();
        let v = VersionInfo::parse(&lines).unwrap();
        assert_eq!(v.serial, "H1510998");
        let mut out = Vec::new();
        v.write(&mut out);
        assert_eq!(out, format!("{text}\n").into_bytes());
    }

    #[test]
    fn inconsistent_params_are_rejected_naming_the_key() {
        let mut p = SensorParams::urg_04lx("x");
        p.front_step = 800;
        assert!(matches!(p.validate(), Err(InfoError::Invalid { key: "AFRT", .. })));
        assert!(matches!(SensorParams::parse(&[b"DMIN:20;4".to_vec()]), Err(InfoError::Missing { key: "MODL", .. })));
        assert!(matches!(parse_kv(b"DMIN:20;5"), Err(InfoError::Checksum { .. })));
    }
}
