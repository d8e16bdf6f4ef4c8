//! Scan-to-submap refinement: Gauss-Newton on Σ (1 − F(T·p))² over the submap's likelihood field,
//! plus a pull towards the predicted pose (Cartographer's Ceres scan matcher, Hess et al. 2016,
//! §IV, eq. (CS) with translation and rotation weights).

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::field::Field;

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
        let Some(step) = solve3(&h, &g) else { break };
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
        // An L-shaped room corner: two walls constrain x, y and θ.
        let mut pts = Vec::new();
        for i in 0..60 {
            let t = i as f64 * 0.05;
            pts.push([t, 2.0]);
            pts.push([3.0, t - 1.0]);
        }
        let mut field = Field::new(0.05, 0.05);
        field.insert(&pts);
        // Hits mark whole cells, so the optimum sits within half a cell of the truth; from an
        // offset guess refinement must reach the same optimum as from the truth.
        let truth = Pose2::new(0.0, 0.0, 0.0);
        let at_truth = refine(&field, &pts, truth, (0.0, 0.0), 30).pose;
        assert!(at_truth.distance_to(&truth) < 0.5 * 0.05 * 1.5, "{at_truth:?}");
        let guess = Pose2::new(0.04, -0.03, 0.02);
        let out = refine(&field, &pts, guess, (0.0, 0.0), 30);
        assert!(out.pose.distance_to(&at_truth) < 0.01 && (out.pose.theta - at_truth.theta).abs() < 0.005, "{:?} vs {at_truth:?}", out.pose);
        // Every point lies on a cell corner, r/√2 from the centres the field is kept at: exp(−(r²/2)/2σ²) = 0.78.
        assert!(out.score > 0.75, "{}", out.score);
    }
}
