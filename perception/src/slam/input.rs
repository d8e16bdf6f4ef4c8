//! CARMEN log entries → [`ScanInput`]s: the odometry at each scan's stamp and its hits in `base`.

use shared_types::carmen::{Entry, LaserScan};
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::ScanInput;

/// Ranges below this are URG error codes (0.007 m = code 7), not distances.
const MIN_RANGE_M: f64 = 0.020;
/// `FLASER` gives no maximum range; CARMEN writes SICK "no return" as ≥ 80 m (SICK LMS maximum).
const FLASER_NO_RETURN_M: f64 = 80.0;

/// How scans were turned into inputs.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct InputStats {
    /// Laser lines in the log.
    pub laser_lines: usize,
    /// Scans dropped: no odometry before them (RAWLASER without ODOM yet; in one of our
    /// recordings, scans before the initial pose).
    pub without_odometry: usize,
    /// Beams dropped (error codes, no return, beyond range).
    pub invalid_beams: usize,
}

/// Odometry of `base` at `t`, linearly interpolated between the bracketing ODOM lines.
fn odom_at(odom: &[(f64, Pose2)], t: f64) -> Option<Pose2> {
    let i = odom.partition_point(|(s, _)| *s <= t);
    if i == 0 {
        return None;
    }
    let (ta, a) = odom[i - 1];
    let Some(&(tb, b)) = odom.get(i) else { return Some(a) };
    let w = if tb > ta { (t - ta) / (tb - ta) } else { 0.0 };
    Some(Pose2::new(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y), wrap_angle(a.theta + w * wrap_angle(b.theta - a.theta))))
}

fn hits(scan: &LaserScan, base_from_laser: &Pose2, stats: &mut InputStats) -> Vec<[f64; 2]> {
    let limit = if scan.max_range > 0.0 { scan.max_range } else { FLASER_NO_RETURN_M };
    let mut out = Vec::with_capacity(scan.ranges.len());
    for (k, &r) in scan.ranges.iter().enumerate() {
        if !(MIN_RANGE_M..limit).contains(&r) {
            stats.invalid_beams += 1;
            continue;
        }
        let a = scan.start_angle + k as f64 * scan.angle_increment;
        let (x, y) = base_from_laser.transform_point(r * a.cos(), r * a.sin());
        out.push([x, y]);
    }
    out
}

/// Scans in log order. Scans with poses (`FLASER`, `ROBOTLASER1`) use their own odometry pose
/// and the laser mount they imply (odometry⁻¹ ∘ laser pose); `RAWLASER` scans take the `ODOM`
/// pose at their stamp and `default_mount`.
pub fn scans_from_entries(entries: &[Entry], default_mount: Pose2) -> (Vec<ScanInput>, InputStats) {
    let mut stats = InputStats::default();
    let odom: Vec<(f64, Pose2)> = entries
        .iter()
        .filter_map(|e| match e {
            Entry::Odom { pose, timestamp, .. } => Some((*timestamp, *pose)),
            _ => None,
        })
        .collect();
    let mut sorted = odom;
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    for entry in entries {
        let Entry::Laser(scan) = entry else { continue };
        stats.laser_lines += 1;
        let (odom_pose, mount) = match scan.poses {
            Some((laser, robot)) => {
                let mount = robot.inverse().compose(&laser);
                // A laser pose far from the odometry pose is a corrected pose, not a mount.
                let mount = if mount.x.hypot(mount.y) < 1.0 && mount.theta.abs() < 0.1 { mount } else { default_mount };
                (robot, mount)
            }
            None => match odom_at(&sorted, scan.timestamp) {
                Some(p) => (p, default_mount),
                None => {
                    stats.without_odometry += 1;
                    continue;
                }
            },
        };
        let points = hits(scan, &mount, &mut stats);
        out.push(ScanInput { stamp: scan.timestamp, odom: odom_pose, points, beam_times: Vec::new(), base_from_laser: mount });
    }
    (out, stats)
}
