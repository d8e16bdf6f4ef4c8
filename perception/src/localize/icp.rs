//! ICP, thesis §6 step 6, with what the thesis lacked: a correspondence distance that shrinks as
//! the match tightens (leftovers of unknown objects stop pulling), convergence on the update
//! size, a full SE(2) result and a degeneracy flag.

use nalgebra::Matrix3;
use shared_types::config::perception::Icp;
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::align::PairSums;
use super::align_line::LineSums;
use super::degeneracy::is_degenerate;
use super::Cloud;

/// The limit follows this multiple of the median correspondence distance: aligned scans have a
/// median near the noise (~1 cm), so the limit reaches its end value within a few iterations,
/// while a scan still 20 cm off keeps a wide limit.
const MEDIAN_FACTOR: f64 = 3.0;
/// … and shrinks at least by this factor per iteration, so it always reaches the end value.
const MIN_SHRINK: f64 = 0.85;

/// How a correspondence is scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Metric {
    /// Distance to the nearest target point, solved by SVD (the thesis, [`super::align`]).
    /// Converges linearly: along a wall only the 1 cm spacing of map points and the corners
    /// pull, so it often needs more than 30 iterations to settle to 0.1 mm (see the benchmark).
    PointToPoint,
    /// Distance to the nearest target point's local line (its normal from [`Cloud::normals`]),
    /// solved by Gauss–Newton ([`super::align_line`]). Converges in a few iterations.
    #[default]
    PointToLine,
}

/// The outcome of one registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// `target_from_source`: with the map as target, `map_from_base`.
    pub pose: Pose2,
    /// RMS point-to-point distance of the last iteration's correspondences (m); NaN when none.
    pub rms_m: f64,
    /// Fraction of source points with a correspondence within the last limit, 0…1.
    pub inlier_ratio: f64,
    /// Iterations run.
    pub iterations: u32,
    /// The last update was below the convergence thresholds at the final limit.
    pub converged: bool,
    /// One direction of SE(2) is unconstrained (see [`super::degeneracy`]).
    pub degenerate: bool,
    /// Converged, RMS ≤ `reject_rms_m` and inlier ratio ≥ `min_inlier_ratio`: ICP's own test;
    /// [`super::refine`] adds the quality gate on top.
    pub accepted: bool,
    /// Source points with a correspondence in the last iteration.
    pub inliers: usize,
    /// Point-to-line information matrix `Σ J Jᵀ` of the last correspondences, `J = (n_x, n_y,
    /// (p − c) × n)` in m and rad about the points' centroid `c` (see [`super::degeneracy`]).
    pub information: Matrix3<f64>,
    /// RMS distance of those points from `c` (m): the lever arm that makes radians comparable.
    pub information_length_m: f64,
}

/// One iteration's correspondences, summed.
struct Matches {
    line: LineSums,
    point: PairSums,
    sum_d2: f64,
}

/// Registers `source` (points in the source frame) to `target`, starting at `guess`
/// (`target_from_source`). The statistics come from the last iteration's correspondences (one
/// update stale, below the convergence thresholds when converged), which saves a search pass.
pub fn icp(source: &[[f64; 2]], target: &Cloud, guess: Pose2, params: &Icp, metric: Metric) -> IcpResult {
    icp_until(source, target, guess, params, metric, |_| false)
}

/// [`icp`] that also stops (not converged) as soon as `stop(pose)` holds after an update: the
/// quality gate's ambiguity restarts stop once they are back at the match (issue 18, speed).
pub fn icp_until(source: &[[f64; 2]], target: &Cloud, guess: Pose2, params: &Icp, metric: Metric, stop: impl Fn(&Pose2) -> bool) -> IcpResult {
    let end = params.max_correspondence_end_m.min(params.max_correspondence_start_m);
    let mut pose = guess;
    let mut limit = params.max_correspondence_start_m;
    let mut distances: Vec<f64> = Vec::with_capacity(source.len());
    let mut center = centroid(source, &guess);
    let mut converged = false;
    let mut iterations = 0;
    let mut matches = None;
    let mut two_back: Option<Pose2> = None;
    while iterations < params.max_iterations {
        iterations += 1;
        let m = correspondences(source, target, &pose, limit, center, &mut distances);
        let update = match metric {
            Metric::PointToPoint => m.point.update(),
            Metric::PointToLine => m.line.update(),
        };
        center = m.line.centroid().unwrap_or(center);
        matches = Some(m);
        let Some((update, step_m)) = update else { break };
        let before = pose;
        pose = update.compose(&pose);
        // Convergence only counts at the final limit: a small step with a wide limit may still
        // be held back by points of unknown objects.
        let small = step_m < params.converge_translation_m && update.theta.abs() < params.converge_rotation_rad;
        // Noisy data can flip nearest neighbours back and forth: the pose then alternates
        // between two states a fraction of a millimetre apart. That is as converged as
        // discrete correspondences get; the optimum lies between the two.
        let cycled = two_back.is_some_and(|p: Pose2| {
            pose.distance_to(&p) < params.converge_translation_m && wrap_angle(pose.theta - p.theta).abs() < params.converge_rotation_rad
        });
        if (small || cycled) && limit <= end {
            if cycled && !small {
                pose = Pose2::new((pose.x + before.x) / 2.0, (pose.y + before.y) / 2.0, wrap_angle(before.theta + wrap_angle(pose.theta - before.theta) / 2.0));
            }
            converged = true;
            break;
        }
        if stop(&pose) {
            break;
        }
        two_back = Some(before);
        limit = (limit * MIN_SHRINK).min(MEDIAN_FACTOR * median_of(&mut distances)).max(end);
    }
    let count = matches.as_ref().map_or(0, |m| m.point.count());
    let rms_m = match &matches {
        Some(m) if count > 0 => (m.sum_d2 / count as f64).sqrt(),
        _ => f64::NAN,
    };
    let inlier_ratio = if source.is_empty() { 0.0 } else { count as f64 / source.len() as f64 };
    let (information, information_length_m) = matches.as_ref().map_or((Matrix3::zeros(), 0.0), |m| m.line.information());
    let degenerate = matches.is_none() || is_degenerate(&information, information_length_m);
    let accepted = converged && rms_m <= params.reject_rms_m && inlier_ratio >= params.min_inlier_ratio;
    IcpResult { pose, rms_m, inlier_ratio, iterations, converged, degenerate, accepted, inliers: count, information, information_length_m }
}

/// Centroid of the source placed by `pose` (reference point of the first point-to-line step).
fn centroid(source: &[[f64; 2]], pose: &Pose2) -> [f64; 2] {
    let n = source.len().max(1) as f64;
    let (sx, sy) = source.iter().fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    let (x, y) = pose.transform_point(sx / n, sy / n);
    [x, y]
}

/// The nearest target point of every source point placed by `pose`; pairs within `limit` are
/// summed for both metrics, their distances recorded in `distances`.
fn correspondences(source: &[[f64; 2]], target: &Cloud, pose: &Pose2, limit: f64, center: [f64; 2], distances: &mut Vec<f64>) -> Matches {
    let mut m = Matches { line: LineSums::new(center), point: PairSums::default(), sum_d2: 0.0 };
    distances.clear();
    for p in source {
        let (x, y) = pose.transform_point(p[0], p[1]);
        if let Some(c) = target.closest_within([x, y], limit) {
            m.line.add([x, y], c.point, c.normal);
            m.point.add([x, y], c.point);
            m.sum_d2 += c.d2;
            distances.push(c.d2.sqrt());
        }
    }
    m
}

fn median_of(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::INFINITY;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}
