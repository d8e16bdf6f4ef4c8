//! The `pwm-sysfs` backend: Linux PWM through `/sys/class/pwm/pwmchipN/pwmM/` (times in ns).
//! Files are opened at configure and kept; the cycle writes `duty_cycle` only when it changes.
//! Writes go at the file position without seeking: sysfs attributes ignore the offset, and in
//! the tests' fake tree (plain files) every write stays visible in order.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use shared_types::config::rt_loop::PwmSysfs as PwmConfig;

use super::{OpenError, WriteError};

/// How long the kernel (udev) gets to create `pwmM/` after an export.
const EXPORT_WAIT: Duration = Duration::from_secs(2);

/// One exported channel with its open attribute files.
struct Channel {
    dir: PathBuf,
    duty_cycle: File,
    enable: File,
    last_duty_ns: u64,
    enabled: bool,
}

/// Two PWM channels, left and right.
pub struct PwmSysfs {
    left: Channel,
    right: Channel,
    period_ns: u64,
}

fn open_attr(path: &Path) -> Result<File, OpenError> {
    OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|source| OpenError::Sysfs { path: path.to_path_buf(), action: "open for writing", source })
}

/// `value` as decimal ASCII plus newline in `buf` (no allocation).
fn decimal(value: u64, buf: &mut [u8; 24]) -> &[u8] {
    let mut digits = [0u8; 20];
    let (mut n, mut len) = (value, 0);
    loop {
        digits[len] = b'0' + (n % 10) as u8;
        len += 1;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    for i in 0..len {
        buf[i] = digits[len - 1 - i];
    }
    buf[len] = b'\n';
    &buf[..=len]
}

fn write_attr(mut file: &File, bytes: &[u8]) -> Result<(), WriteError> {
    file.write_all(bytes).map_err(|e| WriteError::Sysfs(e.raw_os_error().unwrap_or(0)))
}

/// A configure-time write to an open attribute, with the file named on failure.
fn setup(mut file: &File, path: &Path, bytes: &[u8], action: &'static str) -> Result<(), OpenError> {
    file.write_all(bytes).map_err(|source| OpenError::Sysfs { path: path.to_path_buf(), action, source })
}

fn setup_write(path: &Path, bytes: &[u8], action: &'static str) -> Result<(), OpenError> {
    setup(&open_attr(path)?, path, bytes, action)
}

impl Channel {
    /// Exports (when needed) and sets up one channel disabled → period → polarity → neutral →
    /// enabled. Duty goes to 0 first so a period shorter than the old duty is accepted.
    /// `export` is the chip's export file, opened on first need and shared by both channels.
    fn open(chip_dir: &Path, export: &mut Option<File>, channel: u32, period_ns: u64, inverted: bool) -> Result<Channel, OpenError> {
        let dir = chip_dir.join(format!("pwm{channel}"));
        if !dir.join("enable").exists() {
            let export_path = chip_dir.join("export");
            if export.is_none() {
                *export = Some(open_attr(&export_path)?);
            }
            if let Some(file) = export {
                setup(file, &export_path, format!("{channel}\n").as_bytes(), "export")?;
            }
            let waited = Instant::now();
            while !dir.join("enable").exists() {
                if waited.elapsed() > EXPORT_WAIT {
                    return Err(OpenError::NotExported(dir));
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let (enable_path, duty_path) = (dir.join("enable"), dir.join("duty_cycle"));
        let enable = open_attr(&enable_path)?;
        let duty_cycle = open_attr(&duty_path)?;
        setup(&enable, &enable_path, b"0\n", "disable")?;
        setup(&duty_cycle, &duty_path, b"0\n", "zero duty")?;
        let mut buf = [0u8; 24];
        setup_write(&dir.join("period"), decimal(period_ns, &mut buf), "set period")?;
        let polarity: &[u8] = if inverted { b"inversed\n" } else { b"normal\n" };
        setup_write(&dir.join("polarity"), polarity, "set polarity")?;
        let neutral = period_ns / 2;
        setup(&duty_cycle, &duty_path, decimal(neutral, &mut buf), "neutral duty")?;
        setup(&enable, &enable_path, b"1\n", "enable")?;
        Ok(Channel { dir, duty_cycle, enable, last_duty_ns: neutral, enabled: true })
    }

    fn set_duty(&mut self, duty_ns: u64) -> Result<(), WriteError> {
        if duty_ns == self.last_duty_ns {
            return Ok(());
        }
        let mut buf = [0u8; 24];
        write_attr(&self.duty_cycle, decimal(duty_ns, &mut buf))?;
        self.last_duty_ns = duty_ns;
        Ok(())
    }

    fn disable(&mut self) -> Result<(), WriteError> {
        if self.enabled {
            write_attr(&self.enable, b"0\n")?;
            self.enabled = false;
        }
        Ok(())
    }
}

impl PwmSysfs {
    /// Opens and sets up both channels (configure time; may block up to 2 s per export).
    pub fn open(cfg: &PwmConfig) -> Result<PwmSysfs, OpenError> {
        let chip_dir = cfg.sysfs_root.join(format!("pwmchip{}", cfg.chip));
        let mut export = None;
        let left = Channel::open(&chip_dir, &mut export, cfg.left_channel, cfg.period_ns, cfg.inverted)?;
        let right = Channel::open(&chip_dir, &mut export, cfg.right_channel, cfg.period_ns, cfg.inverted)?;
        Ok(PwmSysfs { left, right, period_ns: cfg.period_ns })
    }

    /// Duty 0…1 as nanoseconds of the period.
    pub fn duty_ns(&self, duty: f64) -> u64 {
        let duty = if duty.is_finite() { duty.clamp(0.0, 1.0) } else { 0.5 };
        (duty * self.period_ns as f64).round() as u64
    }

    /// Writes the duties that changed. Real-time safe: a `write(2)` of ≤ 21 bytes per change to
    /// an open file, no allocation. It runs in the cycle on purpose (ros2_control writes the
    /// hardware in its cycle too): a stop reaches the pins in the cycle that decided it and a
    /// failed write faults that cycle; the kernel's PWM driver takes its chip lock for it.
    pub fn write(&mut self, duty_left: f64, duty_right: f64) -> Result<(), WriteError> {
        let (left, right) = (self.duty_ns(duty_left), self.duty_ns(duty_right));
        self.left.set_duty(left)?;
        self.right.set_duty(right)
    }

    /// Neutral on both, then both disabled (idempotent).
    pub fn shutdown(&mut self) -> Result<(), WriteError> {
        let neutral = self.period_ns / 2;
        let left = self.left.set_duty(neutral).and(self.left.disable());
        let right = self.right.set_duty(neutral).and(self.right.disable());
        left.and(right)
    }

    /// The attribute files and bytes that bring the motors to neutral and off, for the panic
    /// hook (which opens them afresh, since the backend may be mid-write when it panics).
    pub fn panic_writes(&self) -> Vec<(PathBuf, Vec<u8>)> {
        let mut buf = [0u8; 24];
        let neutral = decimal(self.period_ns / 2, &mut buf).to_vec();
        let mut writes = Vec::new();
        for ch in [&self.left, &self.right] {
            writes.push((ch.dir.join("duty_cycle"), neutral.clone()));
            writes.push((ch.dir.join("enable"), b"0\n".to_vec()));
        }
        writes
    }
}

impl Drop for PwmSysfs {
    fn drop(&mut self) {
        // Best effort: every way out ends neutral and disabled; errors have nowhere to go here.
        let _ = self.shutdown();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_formatting() {
        let mut buf = [0u8; 24];
        assert_eq!(decimal(0, &mut buf), b"0\n");
        assert_eq!(decimal(25_000, &mut buf), b"25000\n");
        assert_eq!(decimal(u64::MAX, &mut buf), b"18446744073709551615\n");
    }
}
