//! `perception lidar-dump --device PATH [--count N] [--json]`: connect to a URG, print its VV/PP
//! and N scans (stamp, beams, first ranges, error-code counts). Users check a sensor with this.
//! A device that does not exist is an error at once, naming the serial devices that do; with
//! `--wait` the command waits for it to appear (a sensor being plugged in).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use perception::lidar::{LidarDriver, LidarScan};
use shared_types::config::perception::Lidar;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Serial device (e.g. /dev/ttyACM0, or the simulator's pty symlink).
    #[arg(long)]
    pub device: PathBuf,
    /// Scans to print.
    #[arg(long, default_value_t = 10)]
    pub count: u64,
    /// One JSON object per line instead of text.
    #[arg(long)]
    pub json: bool,
    /// Give up when no scan arrives for this long (s).
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
    /// Bit rate (ignored over USB).
    #[arg(long, default_value_t = 115_200)]
    pub baud_rate: u32,
    /// Wait for the device to appear instead of failing when it does not exist.
    #[arg(long)]
    pub wait: bool,
}

/// Serial devices present on this machine (what a user could have meant), sorted.
fn serial_devices() -> Vec<PathBuf> {
    let mut found = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if ["ttyACM", "ttyUSB", "urg"].iter().any(|p| name.starts_with(p)) {
                found.push(entry.path());
            }
        }
    }
    if let Ok(entries) = std::fs::read_dir("/dev/serial/by-id") {
        found.extend(entries.flatten().map(|e| e.path()));
    }
    found.sort();
    found
}

/// Fails at once when `device` does not exist, or with `wait` waits until it does.
fn check_device(device: &std::path::Path, wait: bool) -> anyhow::Result<()> {
    if device.exists() {
        return Ok(());
    }
    if !wait {
        let present = serial_devices();
        let present = if present.is_empty() {
            "none".to_string()
        } else {
            present.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        };
        bail!("{}: no such device (serial devices present: {present}); use --wait to wait for it to appear", device.display());
    }
    eprintln!("perception lidar-dump: waiting for {} to appear …", device.display());
    while !device.exists() {
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

fn error_codes(scan: &LidarScan) -> Vec<(u16, usize)> {
    let mut counts = [0usize; 20];
    for &r in scan.ranges().iter().filter(|&&r| r < 20) {
        counts[usize::from(r)] += 1;
    }
    counts.iter().enumerate().filter(|(_, &n)| n > 0).map(|(code, &n)| (code as u16, n)).collect()
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        bail!("--timeout-s must be > 0, got {}", args.timeout_s);
    }
    check_device(&args.device, args.wait)?;
    let config = Lidar {
        device: args.device.clone(),
        baud_rate: args.baud_rate,
        first_step: 44,
        last_step: 725,
        cluster: 1,
        stall_periods: 3,
        reconnect_initial_s: 0.1,
        reconnect_max_s: 1.0,
    };
    let mut driver = LidarDriver::new(config);
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut printed_info = false;
    let mut printed = 0u64;
    let mut last_scan_at = Instant::now();
    while printed < args.count {
        let scan = driver.poll(Duration::from_millis(200)).cloned();
        if !printed_info {
            if let Some(info) = driver.info() {
                print_info(&args, info);
                printed_info = true;
            }
        }
        match scan {
            Some(scan) => {
                print_scan(&args, &scan)?;
                printed += 1;
                last_scan_at = Instant::now();
            }
            None if last_scan_at.elapsed() >= timeout => {
                let why = driver.last_error().map_or_else(|| "no scan data".to_string(), ToString::to_string);
                bail!("{}: no scan within {:.1} s: {why}", args.device.display(), args.timeout_s);
            }
            None => {}
        }
    }
    let c = driver.counters();
    if args.json {
        println!(
            "{}",
            serde_json::json!({"counters": {"scans": c.scans, "checksum_errors": c.checksum_errors, "malformed": c.malformed,
                "garbage_lines": c.garbage_lines, "stall_restarts": c.stall_restarts, "stream_errors": c.stream_errors,
                "connects": c.connects, "connect_failures": c.connect_failures, "not_urg": c.not_urg,
                "device_lost": c.device_lost, "scip11_switches": c.scip11_switches, "tm_mode_exits": c.tm_mode_exits,
                "timestamp_wraps": c.timestamp_wraps}})
        );
    } else {
        println!("counters: {c:?}");
    }
    Ok(())
}

fn print_info(args: &Args, info: &perception::lidar::SensorInfo) {
    let (v, p) = (&info.version, &info.params);
    if args.json {
        println!(
            "{}",
            serde_json::json!({"device": info.path.display().to_string(), "vendor": v.vendor, "product": v.product,
                "firmware": v.firmware, "protocol": v.protocol, "serial": v.serial, "model": p.model,
                "dmin_mm": p.min_range_mm, "dmax_mm": p.max_range_mm, "ares": p.angular_resolution,
                "amin": p.first_step, "amax": p.last_step, "afrt": p.front_step, "scan_rpm": p.scan_rpm})
        );
    } else {
        println!("device   {}", info.path.display());
        println!("product  {} ({}), firmware {}, serial {}", v.product, v.vendor, v.firmware, v.serial);
        println!("protocol {}", v.protocol);
        println!(
            "params   model {}, range {}..{} mm, steps {}..{} of {} (front {}), {} rpm",
            p.model, p.min_range_mm, p.max_range_mm, p.first_step, p.last_step, p.angular_resolution, p.front_step, p.scan_rpm
        );
    }
}

fn print_scan(args: &Args, scan: &LidarScan) -> anyhow::Result<()> {
    let first: Vec<u16> = scan.ranges().iter().take(8).copied().collect();
    let codes = error_codes(scan);
    if args.json {
        let codes: serde_json::Map<String, serde_json::Value> = codes.iter().map(|(c, n)| (c.to_string(), (*n).into())).collect();
        let line = serde_json::json!({"seq": scan.seq, "sensor_ms": scan.sensor_ms, "scan_stamp_s": scan.scan_stamp.as_secs_f64(),
            "received_stamp_s": scan.received_stamp.as_secs_f64(), "beams": scan.len, "first_ranges_mm": first, "error_codes": codes});
        println!("{}", serde_json::to_string(&line).context("scan as JSON")?);
    } else {
        let codes: Vec<String> = codes.iter().map(|(c, n)| format!("{c}×{n}")).collect();
        println!(
            "scan {:>5}  sensor {:>8} ms  stamp {:.6} s  beams {}  first {:?}  errors [{}]",
            scan.seq,
            scan.sensor_ms,
            scan.scan_stamp.as_secs_f64(),
            scan.len,
            first,
            codes.join(" ")
        );
    }
    Ok(())
}
