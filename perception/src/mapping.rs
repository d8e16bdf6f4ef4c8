//! Mapping mode (issue 12): perception without a map. Per scan the too-close verdict (thesis §6
//! step 2, as on a map) and a local scan-matched pose: the SLAM front end of [`crate::slam`]
//! (scan-to-submap Gauss-Newton against the older of two overlapping active submaps, after
//! Hess et al. 2016 §IV) predicted by the model's own motion between scan stamps. The pose
//! lives in the model's frame (its start pose is the operator's initial pose), so the pose fixes
//! keep rt-loop's model right while a person drives. No loop closures and no planning here: the
//! map itself is built afterwards from the recording (`robot map build`), with the back end.
//!
//! Only the two active submaps are kept, so memory stays bounded however long the drive.

use shared_types::config::{PerceptionConfig, RobotConfig};
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

use crate::localize::{filtered_points, ScanGeometry, TooCloseVerdict, TooCloseZone};
use crate::slam::field::Field;
use crate::slam::{scan_match, SlamConfig};

/// Fewer points than this after filtering: the scan is not matched (as in the map builder).
const MIN_POINTS: usize = 20;
/// Gauss-Newton iterations per scan (the map builder's).
const ITERATIONS: usize = 20;
/// A point within this many σ of a field hit counts as an inlier.
const INLIER_SIGMAS: f64 = 2.0;

/// One scan's result in mapping mode.
#[derive(Debug, Clone, Default)]
pub struct MappingResult {
    /// The too-close verdict (None for a scan with no beams).
    pub too_close: Option<TooCloseVerdict>,
    /// The scan-matched pose of `base` in the model's frame, when the match is good. `None`
    /// for the first scan (it defines the frame), a scan with too few points or a doubtful
    /// match: those are never passed on as fixes.
    pub pose_fix: Option<Pose2>,
    /// The pose the scan was inserted at (the prediction when not matched).
    pub pose_in_map: Pose2,
    /// Mean likelihood-field score of the match (0…1; 0 when not matched).
    pub score: f64,
    /// RMS point-to-hit distance implied by the field scores (m).
    pub rms_m: f64,
    /// Points within 2σ of a hit, as a fraction.
    pub inlier_ratio: f64,
    /// Filtered points of the scan in the map frame.
    pub points_in_map: Vec<[f64; 2]>,
}

struct Active {
    inserted: usize,
    field: Field,
}

/// The local mapper: too-close zone, filters and the front end's two active submaps.
pub struct Mapper {
    slam: SlamConfig,
    config: PerceptionConfig,
    robot: RobotConfig,
    zone: Option<(ScanGeometry, usize, TooCloseZone)>,
    active: Vec<Active>,
    /// (model guess, pose) of the previous scan.
    previous: Option<(Pose2, Pose2)>,
    ranges_m: Vec<f64>,
    /// Scans whose match was doubtful (score below the front end's threshold).
    pub doubtful: u64,
}

impl Mapper {
    /// A mapper with no submaps yet.
    pub fn new(config: &PerceptionConfig, robot: &RobotConfig) -> Mapper {
        Mapper {
            // Matching points 5 cm apart here, not the builder's 2.5 cm: this front end has no
            // loop closures to correct its drift, and on two simulated lab drives (URG, 5 cm
            // submaps, example `slam_vs_truth`) 2.5 cm points drifted more, 34.5 → 50.1 and
            // 39.7 → 57.5 mm mean from the truth (issue 12, session 7).
            slam: SlamConfig { voxel: 0.05, ..SlamConfig::default() },
            config: config.clone(),
            robot: robot.clone(),
            zone: None,
            active: Vec::new(),
            previous: None,
            ranges_m: Vec::new(),
            doubtful: 0,
        }
    }

    /// Forgets the submaps: the operator placed the robot anew, so the frame starts again.
    pub fn reset(&mut self) {
        self.active.clear();
        self.previous = None;
    }

    /// The too-close verdict alone (before the model's pose is known).
    pub fn check_only(&mut self, ranges_mm: &[u16], geometry: &ScanGeometry) -> Option<TooCloseVerdict> {
        self.load(ranges_mm, geometry);
        self.zone.as_ref().map(|(_, _, zone)| zone.check(&self.ranges_m))
    }

    fn load(&mut self, ranges_mm: &[u16], geometry: &ScanGeometry) {
        self.ranges_m.clear();
        self.ranges_m.extend(ranges_mm.iter().map(|&mm| f64::from(mm) * 1e-3));
        let beams = ranges_mm.len();
        if !matches!(&self.zone, Some((g, n, _)) if g == geometry && *n == beams) {
            let zone = TooCloseZone::new(
                &self.robot.geometry,
                &self.robot.laser.base_from_laser(),
                geometry,
                beams,
                &self.config.too_close,
                self.config.filters.self_hit_radius_m,
            );
            self.zone = Some((*geometry, beams, zone));
        }
    }

    /// One scan with `guess`, the model pose at the scan's stamp.
    pub fn process(&mut self, ranges_mm: &[u16], geometry: &ScanGeometry, guess: Pose2) -> MappingResult {
        let too_close = self.check_only(ranges_mm, geometry);
        let mut out = MappingResult { too_close, pose_in_map: guess, ..MappingResult::default() };
        let points = filtered_points(&self.ranges_m, geometry, &self.robot.laser.base_from_laser(), &self.config.filters).unwrap_or_default();
        let points = voxel(&points, self.slam.voxel, self.slam.match_range);
        let pose = match self.previous {
            None => guess,
            Some((previous_guess, previous_pose)) => {
                let prediction = previous_pose.compose(&previous_guess.inverse().compose(&guess));
                match self.active.first().filter(|a| a.inserted > 0) {
                    Some(sub) if points.len() >= MIN_POINTS => {
                        let refined = scan_match::refine(&sub.field, &points, prediction, self.slam.prior_weights, ITERATIONS);
                        out.score = refined.score;
                        if refined.score >= self.slam.min_frontend_score {
                            (out.rms_m, out.inlier_ratio) = quality(&sub.field, &points, &refined.pose, self.slam.hit_sigma);
                            out.pose_fix = Some(refined.pose);
                            refined.pose
                        } else {
                            self.doubtful += 1;
                            prediction
                        }
                    }
                    _ => prediction,
                }
            }
        };
        out.pose_in_map = pose;
        self.previous = Some((guess, pose));
        // Two overlapping active submaps, a new one every `submap_scans` (Hess et al. 2016 §III).
        if self.active.last().is_none_or(|a| a.inserted >= self.slam.submap_scans) {
            self.active.push(Active { inserted: 0, field: Field::new(self.slam.submap_resolution, self.slam.hit_sigma) });
        }
        if self.active.len() > 2 {
            self.active.remove(0);
        }
        out.points_in_map = points.iter().map(|p| { let (x, y) = pose.transform_point(p[0], p[1]); [x, y] }).collect();
        for sub in &mut self.active {
            sub.field.insert(&out.points_in_map);
            sub.inserted += 1;
        }
        out
    }
}

/// rt-loop's model pose at the operator's initial pose ±this (m, rad) is the pose applied: at
/// rest rt-loop sets the model exactly (`Model::set_pose`), so anything farther is from before.
const APPLIED_TOLERANCE: f64 = 1e-3;
/// rt-loop's odometry stamped this long after an initial pose without it: rt-loop refused the
/// pose (it only takes one at rest); mapping goes on in rt-loop's frame.
const APPLIED_WAIT_S: f64 = 1.0;

/// Which of rt-loop's odometry carries the operator's initial pose (issue 12). A
/// `SetInitialPose` reaches perception and rt-loop at about the same time, and rt-loop applies it
/// at its next cycle: odometry stamped before that, drained by perception after the command,
/// still carries the old model pose, and a scan stamped in between would get it as its guess
/// (an e2e drive's first scans sat at the origin, 1.1 m from the start, and the map and the
/// local frame were drawn that far off). So after an initial pose the history takes odometry
/// only from the first sample at that pose; scans stamped before it get no guess.
#[derive(Debug, Clone, Copy, Default)]
pub struct InitialPoseGate {
    pending: Option<(Pose2, Stamp)>,
}

impl InitialPoseGate {
    /// The operator sent `pose` at `stamp`: hold odometry back until rt-loop carries it.
    pub fn set(&mut self, pose: Pose2, stamp: Stamp) {
        self.pending = Some((pose, stamp));
    }

    /// Whether rt-loop's odometry sample (`stamp`, `pose`) may enter the history.
    pub fn admit(&mut self, stamp: Stamp, pose: Pose2) -> bool {
        let Some((wanted, sent)) = self.pending else { return true };
        let applied = pose.distance_to(&wanted) <= APPLIED_TOLERANCE && wrap_angle(pose.theta - wanted.theta).abs() <= APPLIED_TOLERANCE;
        if applied || (stamp > sent && stamp.secs_since(sent) > APPLIED_WAIT_S) {
            if !applied {
                tracing::warn!("rt-loop did not take the initial pose {wanted:?} within {APPLIED_WAIT_S} s (it takes one only at rest): mapping in its frame at {pose:?}");
            }
            self.pending = None;
        }
        self.pending.is_none()
    }

    /// Whether odometry is being held back.
    pub fn waiting(&self) -> bool {
        self.pending.is_some()
    }
}

/// One point per voxel of edge `edge`, points beyond `range` dropped.
fn voxel(points: &[[f64; 2]], edge: f64, range: f64) -> Vec<[f64; 2]> {
    let mut seen = std::collections::HashSet::with_capacity(points.len());
    points
        .iter()
        .filter(|p| p[0].hypot(p[1]) <= range && seen.insert(((p[0] / edge).floor() as i64, (p[1] / edge).floor() as i64)))
        .copied()
        .collect()
}

/// (RMS distance, inlier ratio) from the field scores: a score s = exp(−d²/2σ²) means a hit at
/// d = σ·√(−2 ln s); scores below the field's floor count as 3σ away.
fn quality(field: &Field, points: &[[f64; 2]], pose: &Pose2, sigma: f64) -> (f64, f64) {
    let floor = (-4.5f64).exp();
    let mut sum_d2 = 0.0;
    let mut inliers = 0usize;
    for p in points {
        let (x, y) = pose.transform_point(p[0], p[1]);
        let s = field.sample(x, y).0.clamp(floor, 1.0);
        let d2 = -2.0 * s.ln() * sigma * sigma;
        sum_d2 += d2;
        inliers += usize::from(d2 <= (INLIER_SIGMAS * sigma).powi(2));
    }
    let n = points.len().max(1) as f64;
    ((sum_d2 / n).sqrt(), inliers as f64 / n)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use shared_types::config::{self, repo_configs_dir};

    /// Ranges (mm) of a URG-like scan from `pose` inside a 4 m × 3 m box with a pillar.
    fn room_scan(pose: Pose2, geometry: &ScanGeometry, beams: usize) -> Vec<u16> {
        (0..beams)
            .map(|i| {
                let a = pose.theta + geometry.angle(i);
                let (dx, dy) = (a.cos(), a.sin());
                let mut best = f64::INFINITY;
                // Walls x = 0, 4 and y = 0, 3.
                for (t, ok) in [((0.0 - pose.x) / dx, dx < 0.0), ((4.0 - pose.x) / dx, dx > 0.0), ((0.0 - pose.y) / dy, dy < 0.0), ((3.0 - pose.y) / dy, dy > 0.0)] {
                    if ok && t > 0.0 {
                        best = best.min(t);
                    }
                }
                // A square pillar 2.8…3.1 × 0.6…0.9 (breaks the box's symmetry).
                for k in 0..4000 {
                    let t = k as f64 * 0.001;
                    let (x, y) = (pose.x + t * dx, pose.y + t * dy);
                    if (2.8..3.1).contains(&x) && (0.6..0.9).contains(&y) {
                        best = best.min(t);
                        break;
                    }
                }
                (best * 1000.0).round().min(5600.0) as u16
            })
            .collect()
    }

    #[test]
    fn scan_matching_corrects_a_drifting_model_and_refuses_a_blind_scan() {
        let cfg: PerceptionConfig = config::load(&repo_configs_dir().join("perception.toml")).unwrap();
        let mut robot: RobotConfig = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
        robot.laser.x_m = 0.0;
        robot.laser.y_m = 0.0;
        robot.laser.yaw_rad = 0.0;
        let geometry = ScanGeometry { start_angle: -2.0944, angle_increment: 2.0944 * 2.0 / 681.0, max_range: 0.0 };
        let mut mapper = Mapper::new(&cfg, &robot);
        // The true robot drives 1 m along x; the model believes it drove 10 % less (the plant
        // moves less than commanded, thesis §3).
        let mut worst: f64 = 0.0;
        for k in 0..=50 {
            let truth = Pose2::new(1.0 + 0.02 * k as f64, 1.5, 0.0);
            let model = Pose2::new(1.0 + 0.018 * k as f64, 1.5, 0.0);
            let result = mapper.process(&room_scan(truth, &geometry, 682), &geometry, model);
            if k == 0 {
                assert!(result.pose_fix.is_none(), "the first scan defines the frame");
                continue;
            }
            let fix = result.pose_fix.unwrap();
            worst = worst.max(fix.distance_to(&truth));
            assert!(result.inlier_ratio > 0.8 && result.rms_m < 0.03, "{result:?}");
        }
        // The model is 10 cm off at the end; the front end drifts too (no loop closures here),
        // but far less: measured 2.6 cm after 1 m.
        println!("mapping front end: worst {worst:.4} m after 1 m, model alone 0.100 m");
        assert!(worst < 0.035, "scan matching keeps the pose within 3.5 cm over 1 m: worst {worst}");
        // A scan that sees nothing (all beams out of range) is not matched, let alone passed on.
        let blind = vec![0u16; 682];
        assert!(mapper.process(&blind, &geometry, Pose2::new(2.0, 1.5, 0.0)).pose_fix.is_none());
        assert!(mapper.check_only(&room_scan(Pose2::new(0.2, 1.5, 0.0), &geometry, 682), &geometry).is_some());
    }
    #[test]
    fn odometry_from_before_the_initial_pose_is_held_back() {
        use crate::odom_history::OdomHistory;
        let ms = |m: u64| Stamp { nanos: 1_000_000_000 + m * 1_000_000 };
        let start = Pose2::new(0.5, 1.0, std::f64::consts::FRAC_PI_4);
        let (mut gate, mut history) = (InitialPoseGate::default(), OdomHistory::new(2.0));
        // The command at 10 ms; perception clears its history and drains odometry afterwards:
        // rt-loop's samples up to 12 ms still carry the old pose (it applied the pose at 13 ms).
        gate.set(start, ms(10));
        history.clear();
        for m in 5..=20 {
            let pose = if m < 13 { Pose2::default() } else { start };
            if gate.admit(ms(m), pose) {
                history.push(ms(m), pose);
            }
        }
        assert!(!gate.waiting());
        // A scan stamped at 11 ms has no model pose (neither the old one nor a made-up one) …
        assert_eq!(history.at(ms(11), 0.2), None);
        // … and one stamped after the pose was applied has it exactly.
        assert_eq!(history.at(ms(15), 0.2), Some(start));
        // rt-loop refusing the pose (driving): after 1 s of its odometry, its own frame.
        gate.set(start, ms(30));
        assert!(!gate.admit(ms(500), Pose2::new(2.0, 0.0, 0.0)));
        assert!(gate.admit(ms(1031), Pose2::new(2.0, 0.0, 0.0)));
    }
}
