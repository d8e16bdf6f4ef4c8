//! Sub-cell refinement after the lattice search, as Cartographer follows its fast correlative
//! matcher with a continuous one (Hess et al. 2016 §IV.B, Eq. 4: least squares on an interpolated
//! grid). Here the grid is a signed distance to the wall surface, bilinearly interpolated: cell
//! centres hold +d − res/2 in free space and −(d − res/2) inside walls, so the interpolated zero
//! lies on the cell edges where the laser hits, not on occupied cell centres (half a cell off).

use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use nalgebra::{Matrix3, Vector3};

use crate::localize::degeneracy::eigen_ratio;
use crate::plan::{squared_edt, EdtScratch, FAR};

/// A refined pose and how well the points pin it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubCell {
    /// `map_from_base`.
    pub pose: Pose2,
    /// RMS signed distance of the inliers (m).
    pub rms_m: f64,
    /// Points within the inlier distance.
    pub inliers: usize,
    /// λ_min / λ_max of the information matrix (rotation scaled by the points' RMS range,
    /// [`crate::localize::degeneracy::eigen_ratio`]): near 0 when one direction is unconstrained.
    pub eigen_ratio: f64,
}

/// Signed distance (m) to the nearest wall surface, per cell of a map.
#[derive(Debug, Clone)]
pub struct DistanceField {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    cap_m: f64,
    signed: Vec<f32>,
}

impl DistanceField {
    /// The field of `map`, exact up to `cap_m` (farther is `cap_m`); unknown cells count as free.
    pub fn from_occupancy(map: &OccupancyGrid, cap_m: f64) -> DistanceField {
        let (w, h, res) = (map.width, map.height, map.resolution);
        let cap_cells = (cap_m / res).ceil() as u32 + 1;
        let (mut to_wall, mut to_free, mut scratch) = (Vec::new(), Vec::new(), EdtScratch::default());
        squared_edt(w, h, |i| map.cells[i] > 50, false, cap_cells, &mut to_wall, &mut scratch);
        squared_edt(w, h, |i| map.cells[i] <= 50, false, cap_cells, &mut to_free, &mut scratch);
        let half = 0.5 * res;
        let signed = (0..w * h)
            .map(|i| {
                let d = |d2: u32| if d2 == FAR { cap_m } else { (f64::from(d2).sqrt() * res).min(cap_m + half) };
                let value = if map.cells[i] > 50 { -(d(to_free[i]) - half) } else { d(to_wall[i]) - half };
                value.clamp(-cap_m, cap_m) as f32
            })
            .collect();
        DistanceField { width: w, height: h, resolution: res, origin: map.origin, cap_m, signed }
    }

    /// Signed distance at the `map` point (x, y) and its gradient (bilinear between cell centres);
    /// `None` off the grid.
    pub fn sample(&self, x: f64, y: f64) -> Option<(f64, [f64; 2])> {
        let (gx, gy) = self.origin.inverse().transform_point(x, y);
        let (u, v) = (gx / self.resolution - 0.5, gy / self.resolution - 0.5);
        let (i, j) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - j);
        let (i, j) = (i as i64, j as i64);
        if i < 0 || j < 0 || i + 1 >= self.width as i64 || j + 1 >= self.height as i64 {
            return None;
        }
        let at = |a: i64, b: i64| f64::from(self.signed[b as usize * self.width + a as usize]);
        let (d00, d10, d01, d11) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
        let value = d00 * (1.0 - fu) * (1.0 - fv) + d10 * fu * (1.0 - fv) + d01 * (1.0 - fu) * fv + d11 * fu * fv;
        let du = ((d10 - d00) * (1.0 - fv) + (d11 - d01) * fv) / self.resolution;
        let dv = ((d01 - d00) * (1.0 - fu) + (d11 - d10) * fu) / self.resolution;
        let (s, c) = self.origin.theta.sin_cos();
        Some((value, [c * du - s * dv, s * du + c * dv]))
    }

    /// Gauss–Newton on Σ d(pose ∘ pᵢ)² from `start` over the points within `inlier_m` of a wall
    /// (the rest are clutter or another room), at most `iterations` steps.
    pub fn refine(&self, points_in_base: &[[f64; 2]], start: Pose2, inlier_m: f64, iterations: usize) -> SubCell {
        let mut pose = start;
        let inlier = inlier_m.min(self.cap_m);
        for _ in 0..iterations {
            let (mut h, mut g) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
            let (s, c) = pose.theta.sin_cos();
            for p in points_in_base {
                let (x, y) = pose.transform_point(p[0], p[1]);
                let Some((d, grad)) = self.sample(x, y) else { continue };
                if d.abs() > inlier {
                    continue;
                }
                let j = [grad[0], grad[1], grad[0] * (-s * p[0] - c * p[1]) + grad[1] * (c * p[0] - s * p[1])];
                for a in 0..3 {
                    g[a] += j[a] * d;
                    for b in 0..3 {
                        h[a][b] += j[a] * j[b];
                    }
                }
            }
            // Levenberg damping keeps a flat direction (a corridor) from running away.
            for (a, row) in h.iter_mut().enumerate() {
                row[a] = row[a] * 1.01 + 1e-6;
            }
            let Some(step) = solve3(h, g) else { break };
            pose = Pose2::new(pose.x - step[0], pose.y - step[1], shared_types::geometry::wrap_angle(pose.theta - step[2]));
            if step[0].hypot(step[1]) < 1e-5 && step[2].abs() < 1e-5 {
                break;
            }
        }
        let (mut sum, mut n, mut spread) = (0.0, 0usize, 0.0);
        let mut h = Matrix3::zeros();
        let (s, c) = pose.theta.sin_cos();
        for p in points_in_base {
            let (x, y) = pose.transform_point(p[0], p[1]);
            if let Some((d, grad)) = self.sample(x, y).filter(|(d, _)| d.abs() <= inlier) {
                sum += d * d;
                n += 1;
                spread += p[0] * p[0] + p[1] * p[1];
                let j = Vector3::new(grad[0], grad[1], grad[0] * (-s * p[0] - c * p[1]) + grad[1] * (c * p[0] - s * p[1]));
                h += j * j.transpose();
            }
        }
        let length = if n == 0 { 1.0 } else { (spread / n as f64).sqrt() };
        SubCell { pose, rms_m: if n == 0 { f64::INFINITY } else { (sum / n as f64).sqrt() }, inliers: n, eigen_ratio: eigen_ratio(&h, length) }
    }
}

/// Solves the symmetric 3 × 3 system `h x = g` (Cramer's rule); `None` when singular.
fn solve3(h: [[f64; 3]; 3], g: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(h);
    if !d.is_finite() || d.abs() < 1e-12 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = h;
        for r in 0..3 {
            m[r][k] = g[r];
        }
        *xk = det(m) / d;
    }
    Some(x)
}
