//! Motion compensation ("de-skewing") of a sweep: a URG-04LX beam is measured up to 70 ms after
//! the scan's stamp (scip2.md §4, 97.66 µs per step), from where the base had moved by then.
//! Each point is moved by the base's motion at its own time under constant velocity over the
//! sweep. The velocity is the SLAM's own: the front end's previous motion, then its refined
//! one; the grid's from the optimised poses (Cartographer's pose extrapolator does the same,
//! Hess et al. 2016 §III). Not rt-loop's model: that one integrates the commanded motion,
//! which the plant fulfils only to 62–93 % (thesis §3, Table 6-1), and turns a 0.41 rad/s turn
//! into 0.6 rad/s plus correction steps: a skew of ~0.4° per scan that the front end turns
//! into a heading error.

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::ScanInput;

/// Scans further apart than this (s) say nothing about the motion during a sweep.
const MAX_GAP_S: f64 = 1.0;

/// Velocity of `base` in its own frame (m/s, m/s, rad/s) from pose `a` at `ta` to `b` at `tb`;
/// zero when the stamps do not advance or lie too far apart.
pub fn twist(a: &Pose2, ta: f64, b: &Pose2, tb: f64) -> Pose2 {
    let dt = tb - ta;
    if !(dt > 0.0 && dt < MAX_GAP_S) {
        return Pose2::default();
    }
    let rel = a.inverse().compose(b);
    Pose2::new(rel.x / dt, rel.y / dt, wrap_angle(rel.theta) / dt)
}

/// `scan`'s points (in `base` at the stamp, as measured) moved to where `base` was at each
/// point's time under `twist`; the points unchanged when the scan has no beam times.
pub fn deskew(scan: &ScanInput, twist: &Pose2, out: &mut Vec<[f64; 2]>) {
    out.clear();
    if scan.beam_times.len() != scan.points.len() || (twist.x == 0.0 && twist.y == 0.0 && twist.theta == 0.0) {
        out.extend_from_slice(&scan.points);
        return;
    }
    out.extend(scan.points.iter().zip(&scan.beam_times).map(|(p, &t)| {
        let (x, y) = Pose2::new(twist.x * t, twist.y * t, twist.theta * t).transform_point(p[0], p[1]);
        [x, y]
    }));
}

/// The scans de-skewed with the motion between the optimised poses around each (central
/// difference), for the grid.
pub fn with_poses(scans: &[ScanInput], poses: &[Pose2]) -> Vec<ScanInput> {
    let mut out = Vec::with_capacity(scans.len());
    for (i, scan) in scans.iter().enumerate() {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(scans.len() - 1));
        let v = twist(&poses[a], scans[a].stamp, &poses[b], scans[b].stamp);
        let mut points = Vec::with_capacity(scan.points.len());
        deskew(scan, &v, &mut points);
        out.push(ScanInput { points, beam_times: Vec::new(), ..scan.clone() });
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_turning_sweep_is_straightened_by_its_own_motion() {
        // A wall at x = 2 m seen while turning at 0.5 rad/s: each beam's point, measured in the
        // base frame of its own time, lies off the wall in the stamp's frame until de-skewed.
        let omega = 0.5;
        let (mut points, mut times) = (Vec::new(), Vec::new());
        for k in 0..100 {
            let t = k as f64 * 0.0007;
            let y = -1.0 + 0.02 * k as f64;
            // The wall point (2, y) in the stamp's frame, seen from the base rotated by ω·t.
            let (x, yy) = Pose2::new(0.0, 0.0, omega * t).inverse().transform_point(2.0, y);
            points.push([x, yy]);
            times.push(t);
        }
        let scan = ScanInput { stamp: 0.0, odom: Pose2::default(), points, beam_times: times, base_from_laser: Pose2::default() };
        let v = twist(&Pose2::default(), 0.0, &Pose2::new(0.0, 0.0, omega * 0.1), 0.1);
        assert!((v.theta - omega).abs() < 1e-12);
        let mut out = Vec::new();
        deskew(&scan, &v, &mut out);
        assert!(out.iter().all(|p| (p[0] - 2.0).abs() < 1e-9), "{out:?}");
        assert!(scan.points.iter().any(|p| (p[0] - 2.0).abs() > 0.01), "the raw sweep is skewed");
        // No motion, or no beam times: unchanged.
        deskew(&scan, &Pose2::default(), &mut out);
        assert_eq!(out, scan.points);
        assert_eq!(twist(&Pose2::default(), 0.0, &Pose2::new(1.0, 0.0, 0.0), 5.0), Pose2::default());
    }
}
