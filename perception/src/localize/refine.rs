//! Refinement and quality gate (issue 18): ICP from a guess against a map, then a verdict that a
//! caller can trust. The per-scan localiser, global localisation (after its branch-and-bound
//! search) and map building all call [`refine`]; a match the gate is not sure of is rejected with
//! the reason, never passed on as good (dead reckoning goes on).
//!
//! The gate asks, in order: did ICP settle (converged, RMS consistent with the sensor noise,
//! enough of the scan matched); are there enough matched points; is every direction of SE(2)
//! pinned (degeneracy ratio and the pose's standard deviation from the information matrix,
//! Censi ICRA 2007 in its simplest form `Σ = σ² H⁻¹`); does the match explain the scan better
//! than the guess did; and does ICP, restarted off the match along its weakest direction, come
//! back (no distinct solution nearby that fits as well).

use nalgebra::{Matrix2, Matrix3};
use shared_types::config::perception::Icp;
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::degeneracy::eigen_ratio;
use super::icp::icp_until;
use super::{icp, Cloud, IcpResult, Metric};

/// An ambiguity restart within this fraction of `distinct_m` / `distinct_rad` of the match has
/// come back: it is stopped there (not distinct) instead of run to ICP's 0.1 mm convergence,
/// which took most of the gate's time (perf, depot benchmark). The match is ICP's fixed point,
/// so a restart that close has nowhere else to go.
const RETURNED_FRACTION: f64 = 0.25;

/// The gate's thresholds. `Default` holds the values measured on the depot and lab datasets
/// (see ARCHITECTURE.md, "Localisation"); [`Gate::from_icp`] takes RMS and inlier limits from
/// `perception.toml` `[icp]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gate {
    /// Matched points needed at least (the depot's wrong matches came from < 50 points).
    pub min_inliers: usize,
    /// Smallest λ_min / λ_max of the scaled information matrix ([`super::degeneracy`]).
    pub min_eigen_ratio: f64,
    /// Floor of the residual standard deviation used for the pose covariance (m): the sensor's
    /// noise, so a lucky low RMS does not make a weak geometry look certain.
    pub sensor_sd_m: f64,
    /// Largest standard deviation of the position along its worst direction (m).
    pub max_sd_m: f64,
    /// Largest standard deviation of the heading (rad).
    pub max_sd_rad: f64,
    /// Largest RMS of the matched points' distances (m).
    pub max_rms_m: f64,
    /// … and at most this multiple of `sensor_sd_m`: residuals consistent with the sensor noise.
    /// A match 10 cm off on the depot's repeated shelves fitted with 1.9 cm RMS, the true one
    /// with about the noise (1 cm).
    pub max_rms_to_sensor: f64,
    /// Smallest fraction of the scan points matched.
    pub min_inlier_ratio: f64,
    /// Residuals beyond this (m) count as this in the cost that compares match and guess.
    pub cost_truncation_m: f64,
    /// How far off the match the ambiguity restarts begin (m, along the weakest direction).
    pub restart_shift_m: f64,
    /// A restart ending farther than this (m) from the match is a distinct solution …
    pub distinct_m: f64,
    /// … or turned by more than this (rad).
    pub distinct_rad: f64,
    /// A distinct solution with a cost below `own cost × this` makes the match ambiguous.
    pub ambiguity_cost_ratio: f64,
}

impl Default for Gate {
    fn default() -> Gate {
        Gate {
            min_inliers: 50,
            min_eigen_ratio: super::degeneracy::DEGENERATE_EIGEN_RATIO,
            sensor_sd_m: 0.01,
            max_sd_m: 0.004,
            max_sd_rad: 0.003,
            max_rms_m: 0.035,
            max_rms_to_sensor: 1.5,
            min_inlier_ratio: 0.6,
            cost_truncation_m: 0.05,
            restart_shift_m: 0.1,
            distinct_m: 0.02,
            distinct_rad: 0.0175,
            ambiguity_cost_ratio: 1.5,
        }
    }
}

impl Gate {
    /// The default gate with `[icp]`'s `reject_rms_m` and `min_inlier_ratio`.
    pub fn from_icp(params: &Icp) -> Gate {
        Gate { max_rms_m: params.reject_rms_m, min_inlier_ratio: params.min_inlier_ratio, ..Gate::default() }
    }
}

/// Why a match was rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// ICP did not settle within its iterations.
    NotConverged,
    /// Residual RMS above the gate (m).
    Residuals {
        /// RMS (m).
        rms_m: f64,
    },
    /// Too small a fraction of the scan matched.
    FewInliers {
        /// Fraction matched.
        ratio: f64,
    },
    /// Too few points matched.
    TooFewPoints {
        /// Points matched.
        inliers: usize,
    },
    /// One direction of SE(2) is (nearly) unconstrained.
    Degenerate {
        /// λ_min / λ_max.
        eigen_ratio: f64,
    },
    /// The pose's standard deviation is above the gate.
    Uncertain {
        /// Position sd along the worst direction (m).
        sd_m: f64,
        /// Heading sd (rad).
        sd_rad: f64,
    },
    /// The match explains the scan no better than the guess.
    WorseThanGuess {
        /// Truncated mean squared residual at the guess (m²).
        guess_cost: f64,
        /// … at the match.
        cost: f64,
    },
    /// ICP restarted nearby settled on a distinct pose that fits about as well.
    Ambiguous {
        /// The other solution.
        other: Pose2,
    },
}

impl Rejection {
    /// The scan fits the map badly where it matched (residuals above the noise, too few of its
    /// points near the map): evidence against the pose, which counts toward LOST. The other
    /// rejections say the scan pins the pose too weakly (too few points, a degenerate or
    /// uncertain geometry, a nearby look-alike, ICP unsettled or sliding): no evidence either
    /// way, which is what bounded dead reckoning is for (issue 18: open floor beyond the 5.6 m
    /// range leaves a few points on one wall).
    pub fn contradicts_map(&self) -> bool {
        matches!(self, Rejection::Residuals { .. } | Rejection::FewInliers { .. })
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::NotConverged => write!(f, "ICP did not converge"),
            Rejection::Residuals { rms_m } => write!(f, "residual RMS {:.1} mm too high", rms_m * 1e3),
            Rejection::FewInliers { ratio } => write!(f, "only {:.0} % of the points matched", ratio * 1e2),
            Rejection::TooFewPoints { inliers } => write!(f, "only {inliers} points matched"),
            Rejection::Degenerate { eigen_ratio } => write!(f, "degenerate geometry (eigenvalue ratio {eigen_ratio:.4})"),
            Rejection::Uncertain { sd_m, sd_rad } => write!(f, "uncertain pose (sd {:.1} mm, {:.2}°)", sd_m * 1e3, sd_rad.to_degrees()),
            Rejection::WorseThanGuess { guess_cost, cost } => write!(f, "match cost {cost:.2e} not below the guess's {guess_cost:.2e}"),
            Rejection::Ambiguous { other } => write!(f, "ambiguous: another solution at ({:.3}, {:.3}, {:.3})", other.x, other.y, other.theta),
        }
    }
}

/// The outcome of [`refine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchOutcome {
    /// `map_from_base` found by ICP (use it only when [`MatchOutcome::accepted`]).
    pub pose: Pose2,
    /// `None`: accepted; otherwise the first test that failed.
    pub rejection: Option<Rejection>,
    /// The ICP run (RMS, inliers, iterations, ICP's own convergence flag, information matrix).
    pub icp: IcpResult,
    /// λ_min / λ_max of the scaled information matrix.
    pub eigen_ratio: f64,
    /// Position standard deviation along the worst direction (m).
    pub sd_m: f64,
    /// Heading standard deviation (rad).
    pub sd_rad: f64,
    /// Truncated mean squared residual of the points at the match (m²).
    pub cost: f64,
    /// … at the guess.
    pub guess_cost: f64,
}

impl MatchOutcome {
    /// The gate passed: a pose to use.
    pub fn accepted(&self) -> bool {
        self.rejection.is_none()
    }
}

/// Refines `guess` (`map_from_base`) by ICP of `points_in_base` against `map` and judges the
/// result with `gate`. Allocates (ICP's scratch); not for a real-time loop.
pub fn refine(map: &Cloud, points_in_base: &[[f64; 2]], guess: Pose2, params: &Icp, metric: Metric, gate: &Gate) -> MatchOutcome {
    let result = icp(points_in_base, map, guess, params, metric);
    let (ratio, sd_m, sd_rad) = uncertainty(&result, gate.sensor_sd_m);
    let tau2 = gate.cost_truncation_m * gate.cost_truncation_m;
    let cost = truncated_cost(map, points_in_base, &result.pose, tau2);
    let guess_cost = truncated_cost(map, points_in_base, &guess, tau2);
    let mut outcome = MatchOutcome { pose: result.pose, rejection: None, icp: result, eigen_ratio: ratio, sd_m, sd_rad, cost, guess_cost };
    outcome.rejection = if !result.converged {
        Some(Rejection::NotConverged)
    } else if result.rms_m.is_nan() || result.rms_m > gate.max_rms_m.min(gate.max_rms_to_sensor * gate.sensor_sd_m) {
        Some(Rejection::Residuals { rms_m: result.rms_m })
    } else if result.inlier_ratio < gate.min_inlier_ratio {
        Some(Rejection::FewInliers { ratio: result.inlier_ratio })
    } else if result.inliers < gate.min_inliers {
        Some(Rejection::TooFewPoints { inliers: result.inliers })
    } else if ratio < gate.min_eigen_ratio {
        Some(Rejection::Degenerate { eigen_ratio: ratio })
    } else if !(sd_m <= gate.max_sd_m && sd_rad <= gate.max_sd_rad) {
        Some(Rejection::Uncertain { sd_m, sd_rad })
    } else if cost >= guess_cost && result.pose.distance_to(&guess) > gate.distinct_m {
        // A match that moved but fits no better found nothing; one that stayed is the guess.
        Some(Rejection::WorseThanGuess { guess_cost, cost })
    } else {
        ambiguity(map, points_in_base, &result, cost, params, metric, gate).map(|other| Rejection::Ambiguous { other })
    };
    outcome
}

/// λ_min / λ_max and the position / heading standard deviations, `Σ = σ² H⁻¹` with σ the
/// residual RMS floored at the sensor noise; infinite when `H` is singular.
fn uncertainty(result: &IcpResult, sensor_sd_m: f64) -> (f64, f64, f64) {
    let h: Matrix3<f64> = result.information;
    let ratio = eigen_ratio(&h, result.information_length_m);
    let sigma = if result.rms_m.is_finite() { result.rms_m.max(sensor_sd_m) } else { sensor_sd_m };
    let Some(cov) = h.try_inverse() else { return (ratio, f64::INFINITY, f64::INFINITY) };
    let cov = cov * sigma * sigma;
    let position = Matrix2::new(cov[(0, 0)], cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]);
    let worst = position.symmetric_eigenvalues().max();
    let sd_m = if worst.is_finite() && worst >= 0.0 { worst.sqrt() } else { f64::INFINITY };
    let sd_rad = if cov[(2, 2)].is_finite() && cov[(2, 2)] >= 0.0 { cov[(2, 2)].sqrt() } else { f64::INFINITY };
    (ratio, sd_m, sd_rad)
}

/// Mean over the points of `min(d², τ²)`, `d` the distance to the map at `pose` (m²).
pub fn truncated_cost(map: &Cloud, points_in_base: &[[f64; 2]], pose: &Pose2, tau2: f64) -> f64 {
    if points_in_base.is_empty() {
        return f64::INFINITY;
    }
    // Points farther than τ cost τ² whatever their distance: the map need not find it (asked a
    // hair beyond τ, so the `min` below truncates exactly as before).
    let reach = tau2.sqrt() * (1.0 + 1e-9);
    let sum: f64 = points_in_base
        .iter()
        .map(|p| {
            let (x, y) = pose.transform_point(p[0], p[1]);
            map.closest_within([x, y], reach).map_or(tau2, |c| c.d2.min(tau2))
        })
        .sum();
    sum / points_in_base.len() as f64
}

/// Restarts ICP `restart_shift_m` off the match on both sides of its weakest translation
/// direction; a restart that converges to a distinct pose with a comparable cost is returned.
fn ambiguity(map: &Cloud, points: &[[f64; 2]], result: &IcpResult, cost: f64, params: &Icp, metric: Metric, gate: &Gate) -> Option<Pose2> {
    let h = result.information;
    let position = Matrix2::new(h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
    let eigen = position.symmetric_eigen();
    let weakest = if eigen.eigenvalues[0] <= eigen.eigenvalues[1] { 0 } else { 1 };
    let (dx, dy) = (eigen.eigenvectors[(0, weakest)], eigen.eigenvectors[(1, weakest)]);
    let tau2 = gate.cost_truncation_m * gate.cost_truncation_m;
    for sign in [1.0, -1.0] {
        let s = sign * gate.restart_shift_m;
        let start = Pose2::new(result.pose.x + s * dx, result.pose.y + s * dy, result.pose.theta);
        let returned = |p: &Pose2| {
            p.distance_to(&result.pose) < RETURNED_FRACTION * gate.distinct_m && wrap_angle(p.theta - result.pose.theta).abs() < RETURNED_FRACTION * gate.distinct_rad
        };
        let other = icp_until(points, map, start, params, metric, returned);
        if returned(&other.pose) {
            continue;
        }
        let distinct = other.pose.distance_to(&result.pose) > gate.distinct_m || wrap_angle(other.pose.theta - result.pose.theta).abs() > gate.distinct_rad;
        if other.converged && distinct && truncated_cost(map, points, &other.pose, tau2) < cost * gate.ambiguity_cost_ratio {
            return Some(other.pose);
        }
    }
    None
}
