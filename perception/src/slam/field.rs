//! The likelihood field of a submap: each cell holds max over hits of exp(−d²/2σ²), the
//! probability-like score Cartographer's scan matchers maximise (Hess et al., ICRA 2016, §IV),
//! computed by splatting each hit (so inserting a scan costs O(points), not a distance transform).
//! The distance is from each cell's centre to the hit itself, not to the centre of the hit's
//! cell: snapped hits made the field's peaks sit up to half a cell off the walls, and on 2.5 cm
//! submaps a robot standing still was matched 2–11 mm and 0.2° off its true pose (issue 12,
//! the simulated lab drive against the simulator's true poses).
//! The grid grows as scans reach beyond it.

/// A growable grid of scores in [0, 1] in its submap's frame (m).
#[derive(Debug, Clone)]
pub struct Field {
    /// Cell edge (m).
    pub resolution: f64,
    /// Submap-frame coordinates of cell (0, 0)'s lower-left corner.
    pub origin: [f64; 2],
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major scores.
    pub cells: Vec<f32>,
    /// Cell offsets a hit can reach (within 3σ of the hit's cell, plus one for its place in it).
    kernel: Vec<(i64, i64)>,
    /// 1 / (2σ²) (1/m²).
    inv_two_sigma2: f64,
    /// Per cell, the sum of the hits in it (x, y, relative to the cell's lower-left corner) and
    /// their count: the field is splatted from each cell's mean hit.
    sums: Vec<[f32; 3]>,
    /// The cells holding hits, so a re-splat visits only them.
    hit_cells: Vec<(i64, i64)>,
}

/// Cells added around the grid when it must grow, so growing is rare.
const GROW_MARGIN: usize = 64;

impl Field {
    /// An empty field; `sigma` (m) is the blur of each hit.
    pub fn new(resolution: f64, sigma: f64) -> Field {
        // exp(−d²/2σ²) > 0.01 within d < 3.03σ; a hit lies up to half a cell diagonal from its
        // cell's centre.
        let reach = 3.03 * sigma / resolution + std::f64::consts::FRAC_1_SQRT_2;
        let radius = reach.ceil() as i64;
        let mut kernel = Vec::new();
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                if ((dx * dx + dy * dy) as f64).sqrt() <= reach {
                    kernel.push((dx, dy));
                }
            }
        }
        Field { resolution, origin: [0.0, 0.0], width: 0, height: 0, cells: Vec::new(), kernel, inv_two_sigma2: 1.0 / (2.0 * sigma * sigma), sums: Vec::new(), hit_cells: Vec::new() }
    }

    /// Cell of a point (may be off the grid).
    pub fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        (((x - self.origin[0]) / self.resolution).floor() as i64, ((y - self.origin[1]) / self.resolution).floor() as i64)
    }

    /// Score of cell (ix, iy); 0 off the grid.
    pub fn at(&self, ix: i64, iy: i64) -> f32 {
        if ix < 0 || iy < 0 || ix as usize >= self.width || iy as usize >= self.height {
            return 0.0;
        }
        self.cells[iy as usize * self.width + ix as usize]
    }

    /// Makes the grid cover the box [min, max] (m) plus the kernel.
    fn cover(&mut self, min: [f64; 2], max: [f64; 2]) {
        let r = self.resolution;
        let (x0, y0) = self.cell_of(min[0], min[1]);
        let (x1, y1) = self.cell_of(max[0], max[1]);
        let pad = 8;
        if self.width > 0 && x0 - pad >= 0 && y0 - pad >= 0 && x1 + pad < self.width as i64 && y1 + pad < self.height as i64 {
            return;
        }
        let m = GROW_MARGIN as i64;
        let (gx0, gy0, gx1, gy1) = if self.width == 0 {
            (x0 - m, y0 - m, x1 + m, y1 + m)
        } else {
            (
                (x0 - pad).min(0) - if x0 - pad < 0 { m } else { 0 },
                (y0 - pad).min(0) - if y0 - pad < 0 { m } else { 0 },
                (x1 + pad).max(self.width as i64 - 1) + if x1 + pad >= self.width as i64 { m } else { 0 },
                (y1 + pad).max(self.height as i64 - 1) + if y1 + pad >= self.height as i64 { m } else { 0 },
            )
        };
        let width = (gx1 - gx0 + 1) as usize;
        let height = (gy1 - gy0 + 1) as usize;
        let mut cells = vec![0.0f32; width * height];
        let mut sums = vec![[0.0f32; 3]; width * height];
        for iy in 0..self.height {
            let dst = (iy as i64 - gy0) as usize * width + (-gx0) as usize;
            cells[dst..dst + self.width].copy_from_slice(&self.cells[iy * self.width..(iy + 1) * self.width]);
            if self.sums.len() == self.cells.len() {
                sums[dst..dst + self.width].copy_from_slice(&self.sums[iy * self.width..(iy + 1) * self.width]);
            }
        }
        self.sums = sums;
        for c in &mut self.hit_cells {
            *c = (c.0 - gx0, c.1 - gy0);
        }
        self.origin = [self.origin[0] + gx0 as f64 * r, self.origin[1] + gy0 as f64 * r];
        self.width = width;
        self.height = height;
        self.cells = cells;
    }

    /// Adds hits (submap frame, m).
    pub fn insert(&mut self, hits: &[[f64; 2]]) {
        if hits.is_empty() {
            return;
        }
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in hits {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        self.cover(min, max);
        if self.sums.len() != self.cells.len() {
            self.sums = vec![[0.0; 3]; self.cells.len()];
        }
        let r = self.resolution;
        for p in hits {
            let (cx, cy) = self.cell_of(p[0], p[1]);
            let (ox, oy) = (self.origin[0] + cx as f64 * r, self.origin[1] + cy as f64 * r);
            let s = &mut self.sums[cy as usize * self.width + cx as usize];
            s[0] += (p[0] - ox) as f32;
            s[1] += (p[1] - oy) as f32;
            if s[2] == 0.0 {
                self.hit_cells.push((cx, cy));
            }
            s[2] += 1.0;
        }
        // Re-splat every cell's mean hit: the noise of the hits averages out (thesis §4: the
        // URG's ±1–3 cm), where a max over single hits would make each wall a plateau as thick
        // as the noise, on which the matcher slides (issue 12: a robot standing still drifted
        // 0.25° in 16 s on 2.5 cm submaps).
        self.cells.iter_mut().for_each(|c| *c = 0.0);
        for k in 0..self.hit_cells.len() {
            let (ix, iy) = self.hit_cells[k];
            let s = self.sums[iy as usize * self.width + ix as usize];
            let (ox, oy) = (self.origin[0] + ix as f64 * r, self.origin[1] + iy as f64 * r);
            let mean = [ox + f64::from(s[0] / s[2]), oy + f64::from(s[1] / s[2])];
            self.splat(ix, iy, mean);
        }
    }

    /// Raises the cells around `(cx, cy)` to exp(−d²/2σ²) of their centres' distance to `p`.
    fn splat(&mut self, cx: i64, cy: i64, p: [f64; 2]) {
        let r = self.resolution;
        for &(dx, dy) in &self.kernel {
            let (ix, iy) = (cx + dx, cy + dy);
            if ix >= 0 && iy >= 0 && (ix as usize) < self.width && (iy as usize) < self.height {
                let (ex, ey) = (self.origin[0] + (ix as f64 + 0.5) * r - p[0], self.origin[1] + (iy as f64 + 0.5) * r - p[1]);
                let v = (-(ex * ex + ey * ey) * self.inv_two_sigma2).exp() as f32;
                let c = &mut self.cells[iy as usize * self.width + ix as usize];
                if v > 0.01 && v > *c {
                    *c = v;
                }
            }
        }
    }

    /// Score at a point and its gradient (per m), interpolated bicubically (Catmull-Rom) from
    /// the cell centres, as Cartographer's Ceres matcher does (Hess et al. 2016 §IV): bilinear
    /// interpolation puts the top of a peak that lies between two cell centres on a flat
    /// plateau a cell wide, where the matcher slides (the field is kept from the hits' exact
    /// places, so its peaks lie anywhere in a cell).
    pub fn sample(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let r = self.resolution;
        let gx = (x - self.origin[0]) / r - 0.5;
        let gy = (y - self.origin[1]) / r - 0.5;
        let (ix, iy) = (gx.floor() as i64, gy.floor() as i64);
        let (wx, dwx) = catmull_rom(gx - ix as f64);
        let (wy, dwy) = catmull_rom(gy - iy as f64);
        let (mut v, mut dx, mut dy) = (0.0, 0.0, 0.0);
        for (j, (wyj, dwyj)) in wy.iter().zip(&dwy).enumerate() {
            for (i, (wxi, dwxi)) in wx.iter().zip(&dwx).enumerate() {
                let c = f64::from(self.at(ix - 1 + i as i64, iy - 1 + j as i64));
                v += wxi * wyj * c;
                dx += dwxi * wyj * c;
                dy += wxi * dwyj * c;
            }
        }
        (v.clamp(0.0, 1.0), [dx / r, dy / r])
    }
}

/// Catmull-Rom weights of the four samples at −1, 0, 1, 2 for a point `t` ∈ [0, 1) past
/// sample 0, and their derivatives by `t`.
fn catmull_rom(t: f64) -> ([f64; 4], [f64; 4]) {
    let (t2, t3) = (t * t, t * t * t);
    (
        [(-t3 + 2.0 * t2 - t) / 2.0, (3.0 * t3 - 5.0 * t2 + 2.0) / 2.0, (-3.0 * t3 + 4.0 * t2 + t) / 2.0, (t3 - t2) / 2.0],
        [(-3.0 * t2 + 4.0 * t - 1.0) / 2.0, (9.0 * t2 - 10.0 * t) / 2.0, (-9.0 * t2 + 8.0 * t + 1.0) / 2.0, (3.0 * t2 - 2.0 * t) / 2.0],
    )
}

/// Max-pyramid of a field for branch and bound (Hess et al. 2016, §V-C): level h holds, at cell
/// (x, y), the max of the field over [x, x+2^h) × [y, y+2^h), so a level-h score bounds every
/// finer candidate below it. Stored as u8 to keep a long log's submaps within memory.
#[derive(Debug, Clone)]
pub struct Pyramid {
    /// Same geometry as the field.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell edge (m).
    pub resolution: f64,
    /// Lower-left corner of cell (0, 0) (submap frame, m).
    pub origin: [f64; 2],
    /// Level h at index h.
    pub levels: Vec<Vec<u8>>,
}

impl Pyramid {
    /// Builds `depth` levels (level 0 = the field).
    pub fn new(field: &Field, depth: usize) -> Pyramid {
        let (w, h) = (field.width, field.height);
        let mut levels = vec![field.cells.iter().map(|&v| (v * 255.0).round().clamp(0.0, 255.0) as u8).collect::<Vec<u8>>()];
        for level in 1..depth.max(1) {
            let half = 1usize << (level - 1);
            let prev = &levels[level - 1];
            let mut next = vec![0u8; w * h];
            for y in 0..h {
                for x in 0..w {
                    let mut m = prev[y * w + x];
                    if x + half < w {
                        m = m.max(prev[y * w + x + half]);
                    }
                    if y + half < h {
                        m = m.max(prev[(y + half) * w + x]);
                        if x + half < w {
                            m = m.max(prev[(y + half) * w + x + half]);
                        }
                    }
                    next[y * w + x] = m;
                }
            }
            levels.push(next);
        }
        Pyramid { width: w, height: h, resolution: field.resolution, origin: field.origin, levels }
    }

    /// Level-`level` value at a cell; 0 off the grid.
    pub fn at(&self, level: usize, ix: i64, iy: i64) -> u8 {
        if ix < 0 || iy < 0 || ix as usize >= self.width || iy as usize >= self.height {
            return 0;
        }
        self.levels[level][iy as usize * self.width + ix as usize]
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Vec::len).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grows_and_peaks_at_hits() {
        let mut f = Field::new(0.05, 0.05);
        f.insert(&[[0.0, 0.0]]);
        f.insert(&[[10.0, -5.0]]);
        // A hit on a cell corner reads as the mean of its four cells (bilinear).
        let (v, _) = f.sample(10.0, -5.0);
        assert!(v > 0.6, "{v}");
        let (v0, _) = f.sample(0.0, 0.0);
        assert!(v0 > 0.6, "{v0}");
        assert!(f.sample(5.0, 0.0).0 < 1e-6);
        let p = Pyramid::new(&f, 4);
        let (cx, cy) = f.cell_of(10.0, -5.0);
        // The hit on a corner is r/√2 from the four cells around it: exp(−(r²/2)/2σ²) = 0.78.
        assert_eq!(p.at(3, cx - 7, cy - 7), (255.0 * (-0.25f64).exp()).round() as u8);
    }
}

#[cfg(test)]
mod centroid_tests {
    use super::*;

    #[test]
    fn a_noisy_wall_peaks_at_its_mean() {
        // A wall at y = 1.013 m hit 2 cm above and below alternately: the field peaks on the
        // wall (the hits' mean), not as a plateau between the two noisy lines.
        let mut f = Field::new(0.025, 0.025);
        let hits: Vec<[f64; 2]> = (0..200).map(|k| [k as f64 * 0.01, 1.013 + if k % 2 == 0 { 0.004 } else { -0.004 }]).collect();
        f.insert(&hits);
        let best = (0..100).map(|k| 0.95 + k as f64 * 0.0012).max_by(|a, b| f.sample(1.0, *a).0.total_cmp(&f.sample(1.0, *b).0)).unwrap();
        eprintln!("peak at {best}, value {}", f.sample(1.0, best).0);
        assert!((best - 1.013).abs() < 0.006, "peak at {best}");
        assert!(f.sample(1.0, 1.013).0 > 0.8);
    }
}
