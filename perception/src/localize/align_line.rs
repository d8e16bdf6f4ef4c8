//! One point-to-line ICP update (Censi, ICRA 2008, in its least-squares form): minimise the
//! distances of the scan points to the target's local lines, `Σ ((q_i + δ − m_i)·n_i)²`, with the
//! rotation linearised about the points' centroid. Unlike point-to-point it does not resist
//! sliding along a wall, so it converges in a few iterations instead of tens.

use nalgebra::{Matrix3, Vector3};
use shared_types::Pose2;

/// Normal equations of the matched pairs, summed about a fixed reference point (the centroid
/// of the previous iteration's matches keeps the rotation column well scaled).
#[derive(Debug, Clone, Copy)]
pub struct LineSums {
    center: [f64; 2],
    count: usize,
    sum_q: [f64; 2],
    sum_r2: f64,
    jtj: Matrix3<f64>,
    jtr: Vector3<f64>,
}

impl LineSums {
    /// Sums for points near `center` (any point of the scan's extent; only conditioning).
    pub fn new(center: [f64; 2]) -> LineSums {
        LineSums { center, count: 0, sum_q: [0.0; 2], sum_r2: 0.0, jtj: Matrix3::zeros(), jtr: Vector3::zeros() }
    }

    /// Adds scan point `q` matched to target point `m` with unit normal `n`; a zero normal
    /// (isolated target point) adds nothing.
    pub fn add(&mut self, q: [f64; 2], m: [f64; 2], n: [f64; 2]) {
        if n[0] == 0.0 && n[1] == 0.0 {
            return;
        }
        let (rx, ry) = (q[0] - self.center[0], q[1] - self.center[1]);
        // d/dθ of R(θ)·r at θ = 0 is (−r_y, r_x).
        let j = Vector3::new(n[0], n[1], -ry * n[0] + rx * n[1]);
        let residual = (q[0] - m[0]) * n[0] + (q[1] - m[1]) * n[1];
        self.jtj += j * j.transpose();
        self.jtr += j * residual;
        self.sum_q[0] += q[0];
        self.sum_q[1] += q[1];
        self.sum_r2 += rx * rx + ry * ry;
        self.count += 1;
    }

    /// Pairs that carried a normal.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Centroid of the added scan points (the next iteration's reference).
    pub fn centroid(&self) -> Option<[f64; 2]> {
        (self.count > 0).then(|| [self.sum_q[0] / self.count as f64, self.sum_q[1] / self.count as f64])
    }

    /// The information matrix `JᵀJ` (rotation about the reference) and the points' RMS distance
    /// from the reference (m), for [`super::degeneracy`].
    pub fn information(&self) -> (Matrix3<f64>, f64) {
        (self.jtj, (self.sum_r2 / self.count.max(1) as f64).sqrt())
    }

    /// The motion (applied in the target frame) and how far it moves the reference point (m);
    /// `None` with fewer than three pairs. A tiny damping keeps a degenerate direction (a
    /// corridor's length) at its current value instead of letting it run off.
    pub fn update(&self) -> Option<(Pose2, f64)> {
        if self.count < 3 {
            return None;
        }
        let damping = 1e-9 * self.jtj.trace().max(1e-12);
        let delta = (self.jtj + Matrix3::identity() * damping).cholesky()?.solve(&-self.jtr);
        let (dx, dy, dtheta) = (delta.x, delta.y, delta.z);
        // Rotation by dθ about the reference, then the shift: c + R(r) + δ, as a pose in `target`.
        let (s, c) = dtheta.sin_cos();
        let (cx, cy) = (self.center[0], self.center[1]);
        let update = Pose2::new(cx - (c * cx - s * cy) + dx, cy - (s * cx + c * cy) + dy, dtheta);
        Some((update, dx.hypot(dy)))
    }
}
