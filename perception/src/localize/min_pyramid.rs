//! Lower bounds for the pre-alignment's branch and bound (issue 18, speed): Hess et al. 2016
//! §V.C (Eq. 14–15) turned around for a cost to minimise. [`crate::correlative::Pyramid`] stores
//! maxima of a `u8` likelihood; this stores minima of [`super::DistanceGrid`]'s `u16` truncated
//! squared distances, so the search keeps its exact scores and answers.
//!
//! The coarse lattice of [`super::DistanceGrid::align`] shifts the scan by multiples of `step`
//! cells and scores it on the field min-pooled over ± `pool` cells (`step = 2 pool`); the fine
//! level shifts it by single cells on the field itself (`pool` 0, `step` 1). Level k holds, per
//! cell c, the minimum of the field over the window [c − pool, c + pool + step·(2^k − 1)] in x
//! and y, clipped to the grid: one lookup per point bounds from below the score of every
//! lattice shift of the 2^k × 2^k block starting at c (level 0 would be the pooled field itself;
//! the grid's edge cells' windows are kept beyond the edge). Each level is the minimum of four
//! cells of the one below, `step·2^(k−1)` apart.

/// One level: values for cells c ∈ [−lo, width − lo) × [−lo, height − lo).
#[derive(Debug, Clone)]
struct Level {
    lo: i64,
    width: i64,
    height: i64,
    values: Vec<u16>,
}

impl Level {
    #[inline]
    fn get(&self, cx: i64, cy: i64) -> u16 {
        let (x, y) = (cx + self.lo, cy + self.lo);
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return u16::MAX;
        }
        self.values[(y * self.width + x) as usize]
    }
}

/// Min-grids for blocks of 2, 4, … 2^(depth − 1) lattice shifts (level 0, one shift, is the
/// pooled field the search scores leaves on: it is not kept here a second time).
#[derive(Debug, Clone)]
pub struct MinPyramid {
    /// Levels 1 … depth − 1.
    levels: Vec<Level>,
    step: i64,
}

impl MinPyramid {
    /// `depth` (≥ 2) levels over `field` (`width × height`, row-major) for a lattice of `step`
    /// cells scored on `field` min-pooled over ± `pool`: the coarse level pools over
    /// `pool` = step / 2, the fine level (`pool` 0, `step` 1) scores the field itself. Level k
    /// then covers the window [c − pool, c + pool + step·(2^k − 1)]. Builds in O(depth × cells).
    pub fn new(field: &[u16], width: usize, height: usize, pool: usize, step: usize, depth: usize) -> MinPyramid {
        let (w, h, p, step) = (width as i64, height as i64, pool as i64, step.max(1) as i64);
        // Level 0: rows first (in-grid rows, padded columns), then columns.
        let (w0, h0) = (w + 2 * p, h + 2 * p);
        let mut rows = vec![u16::MAX; (h * w0) as usize];
        for y in 0..h {
            let row = &field[(y * w) as usize..((y + 1) * w) as usize];
            for sx in 0..w0 {
                let c = sx - p;
                let (a, b) = ((c - p).max(0), (c + p).min(w - 1));
                if a <= b {
                    rows[(y * w0 + sx) as usize] = row[a as usize..=b as usize].iter().copied().min().unwrap_or(u16::MAX);
                }
            }
        }
        let mut values = vec![u16::MAX; (w0 * h0) as usize];
        for sy in 0..h0 {
            let c = sy - p;
            let (a, b) = ((c - p).max(0), (c + p).min(h - 1));
            for sx in 0..w0 {
                values[(sy * w0 + sx) as usize] = (a..=b).map(|y| rows[(y * w0 + sx) as usize]).min().unwrap_or(u16::MAX);
            }
        }
        drop(rows);
        let mut below = Level { lo: p, width: w0, height: h0, values };
        let mut levels = Vec::with_capacity(depth.saturating_sub(1));
        for k in 1..depth.max(2) {
            let half = step << (k - 1);
            // Cells whose window [c − p, c + p + step·(2^k − 1)] meets the grid.
            let lo = p + step * ((1 << k) - 1);
            let (wk, hk) = (w + lo + p, h + lo + p);
            let mut values = vec![u16::MAX; (wk * hk) as usize];
            for sy in 0..hk {
                for sx in 0..wk {
                    let (cx, cy) = (sx - lo, sy - lo);
                    let v = below.get(cx, cy).min(below.get(cx + half, cy)).min(below.get(cx, cy + half)).min(below.get(cx + half, cy + half));
                    values[(sy * wk + sx) as usize] = v;
                }
            }
            let level = Level { lo, width: wk, height: hk, values };
            levels.push(below);
            below = level;
        }
        levels.push(below);
        // Drop level 0 (the first pushed): the search scores single shifts on its own field.
        levels.remove(0);
        MinPyramid { levels, step }
    }

    /// Number of levels, counting level 0.
    pub fn depth(&self) -> usize {
        self.levels.len() + 1
    }

    /// The lattice step (cells).
    pub fn step(&self) -> i64 {
        self.step
    }

    /// A lower bound (`level` ≥ 1) of the pooled score Σ pooled(c + (dx, dy)) of every lattice
    /// shift (dx + step·i, dy + step·j), 0 ≤ i, j < 2^level, of the points at `cells`.
    #[inline]
    pub fn bound(&self, level: usize, cells: &[(i64, i64)], dx: i64, dy: i64) -> u64 {
        let l = &self.levels[level.clamp(1, self.levels.len()) - 1];
        cells.iter().map(|&(x, y)| u64::from(l.get(x + dx, y + dy))).sum()
    }
}
