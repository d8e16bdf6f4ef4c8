//! Degeneracy of a match (what the thesis lacked): point-to-point ICP always "converges", even
//! in a featureless corridor where sliding along it costs nothing. The point-to-line
//! information matrix `H = Σ J Jᵀ`, `J = (n_x, n_y, ((p − c) × n))`, says how well the
//! correspondences pin each direction of SE(2); a tiny smallest eigenvalue relative to the
//! largest means one direction is unconstrained (Zhang, Kaess & Singh, ICRA 2016).

use nalgebra::{Matrix3, Vector3};

/// λ_min / λ_max below this is degenerate. A room wall seen by 10 % of the points gives ~0.1; a
/// corridor gives ~0 (only normal noise), so 0.02 separates them with margin on both sides.
pub const DEGENERATE_EIGEN_RATIO: f64 = 0.02;

/// λ_min / λ_max of `H` with its rotation row and column divided by `length` (m, the points'
/// RMS distance from `c`), which makes radians comparable with metres; 0 when `H` is empty.
pub fn eigen_ratio(h: &Matrix3<f64>, length: f64) -> f64 {
    let scale = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0 / length.max(1e-6)));
    let eigen = (scale * h * scale).symmetric_eigenvalues();
    let (lo, hi) = (eigen.min(), eigen.max());
    if hi <= 0.0 || !hi.is_finite() {
        0.0
    } else {
        lo.max(0.0) / hi
    }
}

/// True when one direction is left unconstrained.
pub fn is_degenerate(h: &Matrix3<f64>, length: f64) -> bool {
    eigen_ratio(h, length) < DEGENERATE_EIGEN_RATIO
}
