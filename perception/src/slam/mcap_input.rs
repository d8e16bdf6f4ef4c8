//! Our MCAP recordings → [`ScanInput`]s (issue 12: `robot map build drive.mcap`). Each
//! `robot/scan` message carries the raw ranges (mm, URG error codes kept), its exact beam
//! angles and `guess_in_map`, rt-loop's model pose at the scan's stamp: that is the odometry
//! (the model integrates the commanded v, ω, thesis §8). The laser mount comes from the
//! recording's attached `configs/robot.toml`, else `default_mount`. Read through the
//! `recording` crate (via [`crate::replay::load`]), like `perception replay`.

use std::path::Path;

use shared_types::channels::CommandKind;
use shared_types::config::RobotConfig;
use shared_types::Pose2;

use super::input::InputStats;
use super::ScanInput;
use crate::replay::{self, ReplayError};

/// Ranges below this are URG error codes (thesis §4: codes 0…19), not distances (mm).
const MIN_RANGE_MM: u16 = 20;
/// One revolution of the URG-04LX's mirror (600 rpm, scip2.md): a beam `a` radians after the
/// first is measured `a / 2π · 0.1` s after the scan's stamp (97.66 µs per 2π/1024 step).
const REVOLUTION_S: f64 = 0.1;

/// The MCAP file magic (`\x89MCAP0\r\n`).
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Whether the file at `path` starts with the MCAP magic.
pub fn is_mcap(path: &Path) -> bool {
    use std::io::Read as _;
    let mut head = [0u8; 8];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && head == MCAP_MAGIC
}

/// The recording's scans in stamp order with their stamps (s), and the counters. A recording
/// without `robot/scan` is an error naming the file.
pub fn scans_from_recording(path: &Path, default_mount: Pose2) -> Result<(Vec<ScanInput>, InputStats), ReplayError> {
    let rec = replay::load(path)?;
    if let Some(warning) = &rec.warning {
        tracing::warn!("{}: {warning}", path.display());
    }
    let mount = match rec.attached_config::<RobotConfig>("configs/robot.toml", &path.with_file_name("robot.toml"))? {
        Some(robot) => robot.laser.base_from_laser(),
        None => {
            tracing::warn!("{}: no attached robot.toml; laser mount {default_mount:?} from --laser", path.display());
            default_mount
        }
    };
    // The map frame starts at the operator's (last) initial pose: scans before it carry no model
    // pose yet (`robot map record` sends it once rt-loop is up).
    let initial_pose_stamp = rec.commands.iter().filter(|c| c.kind == CommandKind::SetInitialPose as u32).map(|c| c.stamp).max().unwrap_or(0);
    let mut stats = InputStats { laser_lines: rec.scans.len(), ..InputStats::default() };
    let kept: Vec<&replay::RecordedScan> = rec
        .scans
        .iter()
        .filter(|s| {
            let usable = s.guess_in_map.is_finite() && s.scan_stamp > initial_pose_stamp;
            stats.without_odometry += usize::from(!usable);
            usable
        })
        .collect();
    // … and rt-loop applies it a little after its stamp: a scan stamped in between still carries
    // the model pose from before it (issue 12, an e2e drive whose first scan sat at the origin,
    // 1.1 m from the start, and drew the map that far off). Leading scans away from the initial
    // pose are dropped too (the robot stands still there while the recorder sets it).
    let initial = rec.commands.iter().filter(|c| c.kind == CommandKind::SetInitialPose as u32).max_by_key(|c| c.stamp).map(|c| c.pose_in_map);
    let at_initial = |s: &&replay::RecordedScan| {
        initial.is_none_or(|p| s.guess_in_map.distance_to(&p) < 0.05 && shared_types::geometry::wrap_angle(s.guess_in_map.theta - p.theta).abs() < 0.05)
    };
    let first = kept.iter().position(at_initial).unwrap_or(0);
    if first > 0 {
        tracing::warn!("{}: {first} scan(s) after the initial pose's stamp still without it: dropped", path.display());
        stats.without_odometry += first;
    }
    let mut scans = Vec::with_capacity(kept.len() - first);
    for s in &kept[first..] {
        let (mut points, mut beam_times) = (Vec::with_capacity(s.ranges_mm.len()), Vec::with_capacity(s.ranges_mm.len()));
        for (k, &mm) in s.ranges_mm.iter().enumerate() {
            if mm < MIN_RANGE_MM {
                stats.invalid_beams += 1;
                continue;
            }
            let (r, a) = (f64::from(mm) * 1e-3, s.angle_min + k as f64 * s.angle_increment);
            let (x, y) = mount.transform_point(r * a.cos(), r * a.sin());
            points.push([x, y]);
            // The stamp is the first beam's time (the driver's step 44); beam k follows it by
            // its share of the 100 ms revolution. The builder moves each point by the motion
            // up to then (`slam::deskew`): at 0.4 rad/s the last beam of a 240° sweep is 1.5°
            // off otherwise, and the front end turned such skewed scans into a 2–3 cm
            // sideways error while turning in place.
            beam_times.push((k as f64 * s.angle_increment).abs() / std::f64::consts::TAU * REVOLUTION_S);
        }
        scans.push(ScanInput { stamp: s.scan_stamp as f64 * 1e-9, odom: s.guess_in_map, points, beam_times, base_from_laser: mount });
    }
    Ok((scans, stats))
}
