//! Scan-to-submap refinement: Gauss-Newton on Σ (1 − F(T·p))² over the submap's likelihood field,
//! plus a pull towards the predicted pose (Cartographer's Ceres scan matcher, Hess et al. 2016,
//! §IV, eq. (CS) with translation and rotation weights).

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::field::Field;

/// Largest rotation of one Gauss-Newton step (rad): a cell's width at a few metres.
const MAX_ROTATION_STEP: f64 = 0.02;

/// Result of a refinement.
#[derive(Debug, Clone, Copy)]
pub struct Refined {
    /// Pose of the scan's frame in the field's frame.
    pub pose: Pose2,
    /// Mean field score of the points at `pose`, in [0, 1].
    pub score: f64,
}

/// Mean score of `points` (scan frame) at `pose`.
pub fn score(field: &Field, points: &[[f64; 2]], pose: &Pose2) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let sum: f64 = points.iter().map(|p| {
        let (x, y) = pose.transform_point(p[0], p[1]);
        field.sample(x, y).0
    }).sum();
    sum / points.len() as f64
}

/// Refines `guess`; `prior_weights` = (translation, rotation) weights of the pull towards
/// `guess`, relative to the sum over points.
pub fn refine(field: &Field, points: &[[f64; 2]], guess: Pose2, prior_weights: (f64, f64), iterations: usize) -> Refined {
    let mut pose = guess;
    let n = points.len().max(1) as f64;
    let (wt, wr) = (prior_weights.0 * n, prior_weights.1 * n);
    for _ in 0..iterations {
        let (s, c) = pose.theta.sin_cos();
        let mut h = [[0.0f64; 3]; 3];
        let mut g = [0.0f64; 3];
        for p in points {
            let (x, y) = (pose.x + c * p[0] - s * p[1], pose.y + s * p[0] + c * p[1]);
            let (v, grad) = field.sample(x, y);
            let r = 1.0 - v;
            // d(x,y)/dθ = (−s·px − c·py, c·px − s·py)
            let dth = grad[0] * (-s * p[0] - c * p[1]) + grad[1] * (c * p[0] - s * p[1]);
            let j = [-grad[0], -grad[1], -dth];
            for a in 0..3 {
                g[a] += j[a] * r;
                for b in 0..3 {
                    h[a][b] += j[a] * j[b];
                }
            }
        }
        let prior = [pose.x - guess.x, pose.y - guess.y, wrap_angle(pose.theta - guess.theta)];
        for (k, w) in [(0, wt), (1, wt), (2, wr)] {
            h[k][k] += w;
            g[k] += w * prior[k];
        }
        let Some(mut step) = solve3(&h, &g) else { break };
        // A trust region of one cell: the field is a local model of the surface only that far,
        // and near a flat top (gradient ≈ 0) a Gauss-Newton step can be arbitrarily long.
        let scale = (field.resolution / step[0].hypot(step[1])).min(MAX_ROTATION_STEP / step[2].abs()).min(1.0);
        step.iter_mut().for_each(|s| *s *= scale);
        pose = Pose2::new(pose.x - step[0], pose.y - step[1], wrap_angle(pose.theta - step[2]));
        if step[0].hypot(step[1]) < 1e-5 && step[2].abs() < 1e-5 {
            break;
        }
    }
    Refined { pose, score: score(field, points, &pose) }
}

/// Solves the 3×3 system `h x = g` (Cramer's rule); `None` when singular.
pub fn solve3(h: &[[f64; 3]; 3], g: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(h);
    if !d.is_finite() || d.abs() < 1e-18 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = *h;
        for r in 0..3 {
            m[r][k] = g[r];
        }
        *xk = det(&m) / d;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refine_recovers_a_small_offset() {
        // An L-shaped room corner: two walls constrain x, y and θ. The walls lie off the cell
        // grid and the points are spaced unlike the cells, as a laser's are (1.3 cm: the URG's
        // beams at 2 m). The field is kept from the hits' exact places and interpolated
        // bicubically, so refinement comes back to within a third of a cell of the truth (measured 5.8 mm and
        // 0.15° from the truth itself: the interpolant of a sampled peak is not centred on it), from
        // the truth and from an offset guess (snapped hits and bilinear interpolation allowed
        // half a cell).
        let mut pts = Vec::new();
        for i in 0..230 {
            let t = i as f64 * 0.013;
            pts.push([t, 2.013]);
            pts.push([3.007, t - 1.0]);
        }
        let mut field = Field::new(0.025, 0.025);
        field.insert(&pts);
        let truth = Pose2::new(0.0, 0.0, 0.0);
        for guess in [truth, Pose2::new(0.02, -0.015, 0.01)] {
            let out = refine(&field, &pts, guess, (0.0, 0.0), 30);
            assert!(out.pose.distance_to(&truth) < 0.008 && out.pose.theta.abs() < 0.004, "from {guess:?}: {out:?}");
            assert!(out.score > 0.9, "{}", out.score);
        }
    }
}
