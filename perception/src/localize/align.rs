//! One ICP update, thesis §6 step 6: the rigid motion that best maps matched scan points onto
//! their map points (least squares), from the centroids and the SVD of the correlation matrix
//! `W = Σ (m_i − m̄)(d_i − d̄)ᵀ` (Arun, Huang & Blostein 1987).

use nalgebra::{Matrix2, Vector2};
use shared_types::Pose2;

/// Running sums of matched pairs (scan point `d`, map point `m`), so the update needs no
/// second pass and no allocation.
#[derive(Debug, Clone, Copy, Default)]
pub struct PairSums {
    count: f64,
    sum_d: Vector2<f64>,
    sum_m: Vector2<f64>,
    sum_md: Matrix2<f64>,
}

impl PairSums {
    /// Adds one pair.
    pub fn add(&mut self, d: [f64; 2], m: [f64; 2]) {
        let (d, m) = (Vector2::new(d[0], d[1]), Vector2::new(m[0], m[1]));
        self.count += 1.0;
        self.sum_d += d;
        self.sum_m += m;
        self.sum_md += m * d.transpose();
    }

    /// Pairs added.
    pub fn count(&self) -> usize {
        self.count as usize
    }

    /// The motion `m ≈ update ∘ d` and the distance the scan centroid moves (m); `None` with
    /// fewer than two pairs or when the SVD fails (all points coincide).
    pub fn update(&self) -> Option<(Pose2, f64)> {
        if self.count < 2.0 {
            return None;
        }
        let d_mean = self.sum_d / self.count;
        let m_mean = self.sum_m / self.count;
        // Σ (m − m̄)(d − d̄)ᵀ = Σ m dᵀ − n m̄ d̄ᵀ
        let w = self.sum_md - m_mean * d_mean.transpose() * self.count;
        let svd = w.try_svd(true, true, 1e-12, 100)?;
        let (u, v_t) = (svd.u?, svd.v_t?);
        // A reflection (det −1) is not a motion: flip the axis of the smaller singular value.
        let sign = (u * v_t).determinant().signum();
        let rotation = u * Matrix2::new(1.0, 0.0, 0.0, sign) * v_t;
        let translation = m_mean - rotation * d_mean;
        let theta = rotation[(1, 0)].atan2(rotation[(0, 0)]);
        let update = Pose2::new(translation.x, translation.y, theta);
        Some((update, (m_mean - d_mean).norm()))
    }
}
