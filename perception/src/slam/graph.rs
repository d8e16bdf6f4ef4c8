//! The pose graph: nodes are robot poses, edges relative-pose measurements z = X_i⁻¹·X_j with a
//! diagonal information and a Huber kernel on the Mahalanobis residual (g2o's SE(2) edge, Kümmerle
//! et al. ICRA 2011; robust kernels as in Hess et al. 2016 §V-A). Solved by Levenberg–Marquardt;
//! each linear step by block-Jacobi preconditioned conjugate gradients over the 3×3 block-sparse
//! normal equations, which keeps the cost linear in the edges (see README: no solver crate).

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::scan_match::solve3;

/// A relative-pose measurement between two nodes.
#[derive(Debug, Clone, Copy)]
pub struct Edge {
    /// From node.
    pub from: usize,
    /// To node.
    pub to: usize,
    /// X_from⁻¹ · X_to as measured.
    pub measurement: Pose2,
    /// 1/σ² for x, y (in the measurement's frame) and θ.
    pub information: [f64; 3],
    /// Huber threshold on the Mahalanobis norm; `None`: plain least squares.
    pub huber: Option<f64>,
}

type Block = [[f64; 3]; 3];

/// Conjugate-gradient steps per linear solve: an inexact step is fine inside LM (truncated
/// Newton), and the next iteration starts from the better estimate.
const MAX_PCG_ITERATIONS: usize = 1500;
/// Stop when the preconditioned residual has fallen by this factor (squared norm).
const PCG_TOLERANCE: f64 = 1e-12;

/// Residual and Jacobians of one edge (g2o `EdgeSE2`).
fn linearise(xi: &Pose2, xj: &Pose2, z: &Pose2) -> ([f64; 3], Block, Block) {
    let (si, ci) = xi.theta.sin_cos();
    let (sz, cz) = z.theta.sin_cos();
    let (dx, dy) = (xj.x - xi.x, xj.y - xi.y);
    // local = R_iᵀ Δt
    let (lx, ly) = (ci * dx + si * dy, -si * dx + ci * dy);
    let (ex, ey) = (lx - z.x, ly - z.y);
    let e = [cz * ex + sz * ey, -sz * ex + cz * ey, wrap_angle(xj.theta - xi.theta - z.theta)];
    // d(local)/dθ_i = dR_iᵀ/dθ Δt = (−s dx + c dy, −c dx − s dy)
    let (dlx, dly) = (-si * dx + ci * dy, -ci * dx - si * dy);
    let rz = |a: f64, b: f64| [cz * a + sz * b, -sz * a + cz * b];
    let c0 = rz(-ci, si); // d e_t / d x_i  = −R_zᵀ R_iᵀ column x
    let c1 = rz(-si, -ci);
    let c2 = rz(dlx, dly);
    let a = [[c0[0], c1[0], c2[0]], [c0[1], c1[1], c2[1]], [0.0, 0.0, -1.0]];
    let b = [[-c0[0], -c1[0], 0.0], [-c0[1], -c1[1], 0.0], [0.0, 0.0, 1.0]];
    (e, a, b)
}

fn weighted_cost(e: &[f64; 3], info: &[f64; 3], huber: Option<f64>) -> (f64, f64) {
    let s2 = e[0] * e[0] * info[0] + e[1] * e[1] * info[1] + e[2] * e[2] * info[2];
    let s = s2.sqrt();
    match huber {
        Some(d) if s > d => (2.0 * d * s - d * d, d / s),
        _ => (s2, 1.0),
    }
}

/// Total robust cost of the graph at `poses`.
pub fn cost(poses: &[Pose2], edges: &[Edge]) -> f64 {
    edges.iter().map(|ed| weighted_cost(&linearise(&poses[ed.from], &poses[ed.to], &ed.measurement).0, &ed.information, ed.huber).0).sum()
}

/// The result of an optimisation.
#[derive(Debug, Clone, Copy)]
pub struct Summary {
    /// Cost before.
    pub initial_cost: f64,
    /// Cost after.
    pub final_cost: f64,
    /// LM iterations run.
    pub iterations: usize,
}

/// Optimises `poses` in place; node 0 is held fixed (the gauge).
pub fn optimise(poses: &mut [Pose2], edges: &[Edge], max_iterations: usize) -> Summary {
    let n = poses.len();
    let initial_cost = cost(poses, edges);
    let mut current = initial_cost;
    let mut lambda = 1e-4;
    let mut iterations = 0;
    if n < 2 || edges.is_empty() {
        return Summary { initial_cost, final_cost: current, iterations };
    }
    for _ in 0..max_iterations {
        iterations += 1;
        let mut diag = vec![[[0.0; 3]; 3]; n];
        let mut off: Vec<(usize, usize, Block)> = Vec::with_capacity(edges.len());
        let mut g = vec![[0.0; 3]; n];
        for ed in edges {
            let (e, a, b) = linearise(&poses[ed.from], &poses[ed.to], &ed.measurement);
            let (_, w) = weighted_cost(&e, &ed.information, ed.huber);
            let om = [ed.information[0] * w, ed.information[1] * w, ed.information[2] * w];
            let mut ab = [[0.0; 3]; 3];
            for r in 0..3 {
                for c in 0..3 {
                    let (mut aa, mut bb, mut abv) = (0.0, 0.0, 0.0);
                    for k in 0..3 {
                        aa += a[k][r] * om[k] * a[k][c];
                        bb += b[k][r] * om[k] * b[k][c];
                        abv += a[k][r] * om[k] * b[k][c];
                    }
                    diag[ed.from][r][c] += aa;
                    diag[ed.to][r][c] += bb;
                    ab[r][c] = abv;
                }
                for k in 0..3 {
                    g[ed.from][r] += a[k][r] * om[k] * e[k];
                    g[ed.to][r] += b[k][r] * om[k] * e[k];
                }
            }
            off.push((ed.from, ed.to, ab));
        }
        // Gauge: node 0 fixed by a stiff prior.
        for (k, row) in diag[0].iter_mut().enumerate() {
            row[k] += 1e12;
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut damped = diag.clone();
            for d in damped.iter_mut() {
                for (k, row) in d.iter_mut().enumerate() {
                    row[k] += lambda * row[k].max(1e-9);
                }
            }
            let step = pcg(&damped, &off, &g, (4 * n + 100).min(MAX_PCG_ITERATIONS));
            let trial: Vec<Pose2> = poses
                .iter()
                .zip(&step)
                .map(|(p, s)| Pose2::new(p.x - s[0], p.y - s[1], wrap_angle(p.theta - s[2])))
                .collect();
            let c = cost(&trial, edges);
            if c < current {
                poses.copy_from_slice(&trial);
                let rel = (current - c) / current.max(1e-12);
                current = c;
                lambda = (lambda * 0.3).max(1e-9);
                improved = rel > 1e-6;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Summary { initial_cost, final_cost: current, iterations }
}

fn matvec(diag: &[Block], off: &[(usize, usize, Block)], x: &[[f64; 3]], out: &mut [[f64; 3]]) {
    for (i, d) in diag.iter().enumerate() {
        for r in 0..3 {
            out[i][r] = d[r][0] * x[i][0] + d[r][1] * x[i][1] + d[r][2] * x[i][2];
        }
    }
    for &(i, j, ref b) in off {
        for r in 0..3 {
            out[i][r] += b[r][0] * x[j][0] + b[r][1] * x[j][1] + b[r][2] * x[j][2];
            out[j][r] += b[0][r] * x[i][0] + b[1][r] * x[i][1] + b[2][r] * x[i][2];
        }
    }
}

fn dot(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2]).sum()
}

/// Block-Jacobi preconditioned conjugate gradients for H x = g.
fn pcg(diag: &[Block], off: &[(usize, usize, Block)], g: &[[f64; 3]], max_iterations: usize) -> Vec<[f64; 3]> {
    let n = diag.len();
    let precondition = |r: &[[f64; 3]]| -> Vec<[f64; 3]> {
        r.iter().zip(diag).map(|(ri, d)| solve3(d, ri).unwrap_or([0.0; 3])).collect()
    };
    let mut x = vec![[0.0; 3]; n];
    let mut r = g.to_vec();
    let mut z = precondition(&r);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let stop = rz.abs() * PCG_TOLERANCE;
    let mut ap = vec![[0.0; 3]; n];
    for _ in 0..max_iterations {
        if rz.abs() <= stop || rz == 0.0 {
            break;
        }
        matvec(diag, off, &p, &mut ap);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            for k in 0..3 {
                x[i][k] += alpha * p[i][k];
                r[i][k] -= alpha * ap[i][k];
            }
        }
        z = precondition(&r);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            for k in 0..3 {
                p[i][k] = z[i][k] + beta * p[i][k];
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_loop_closes_and_an_outlier_is_damped() {
        // Four sides of a 2 m square, odometry with a heading bias; one true closure and one outlier.
        let truth: Vec<Pose2> = (0..4).map(|k| {
            let th = k as f64 * std::f64::consts::FRAC_PI_2;
            let (x, y) = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)][k];
            Pose2::new(x, y, th)
        }).collect();
        let mut edges = Vec::new();
        let info = [100.0, 100.0, 400.0];
        for k in 0..3 {
            let mut z = truth[k].inverse().compose(&truth[k + 1]);
            z.theta += 0.05;
            edges.push(Edge { from: k, to: k + 1, measurement: z, information: info, huber: None });
        }
        edges.push(Edge { from: 3, to: 0, measurement: truth[3].inverse().compose(&truth[0]), information: info, huber: Some(3.0) });
        edges.push(Edge { from: 2, to: 0, measurement: Pose2::new(5.0, 5.0, 1.0), information: info, huber: Some(3.0) });
        let mut poses = vec![truth[0]];
        for ed in edges.iter().take(3) {
            let last = *poses.last().unwrap();
            poses.push(last.compose(&ed.measurement));
        }
        let before = poses[3].distance_to(&truth[3]);
        let s = optimise(&mut poses, &edges, 50);
        assert!(s.final_cost < s.initial_cost);
        let after = poses[3].distance_to(&truth[3]);
        assert!(after < 0.5 * before, "before {before} after {after}");
    }
}
