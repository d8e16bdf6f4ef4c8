//! The precomputation grids of Hess et al. 2016, §V.C (Eq. 14–15): level k stores, per cell
//! (i, j), the maximum of the base grid over the block [i, i + 2^k) × [j, j + 2^k). A scan
//! placed with translation offset (ox, oy) and scored at level k with one lookup per point
//! therefore bounds, from above, the score of every offset in [ox, ox + 2^k) × [oy, oy + 2^k).
//! Level k is padded by 2^k − 1 cells on the low sides so that blocks reaching over the map's
//! edge keep their in-map part. A parallel "any free" grid bounds where the robot can stand.

use super::MatchGrid;

/// One level: `width × height` cells starting at grid cell (−pad, −pad).
#[derive(Debug, Clone)]
struct Level {
    pad: i64,
    width: i64,
    height: i64,
    values: Vec<u8>,
    any_free: Vec<bool>,
}

impl Level {
    #[inline]
    fn index(&self, ix: i64, iy: i64) -> Option<usize> {
        let (x, y) = (ix + self.pad, iy + self.pad);
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return None;
        }
        Some((y * self.width + x) as usize)
    }
}

/// Max-grids of a [`MatchGrid`] for block widths 1, 2, 4, … 2^(depth − 1).
#[derive(Debug, Clone)]
pub struct Pyramid {
    levels: Vec<Level>,
}

impl Pyramid {
    /// Builds `depth` levels (≥ 1; level 0 is the grid itself). Each level is the max of four
    /// shifted cells of the one below, so building costs O(depth × cells).
    pub fn new(grid: &MatchGrid, depth: usize) -> Pyramid {
        let base = Level {
            pad: 0,
            width: grid.width() as i64,
            height: grid.height() as i64,
            values: grid.values().to_vec(),
            any_free: grid.free().to_vec(),
        };
        let mut levels = vec![base];
        for k in 1..depth.max(1) {
            let below = &levels[k - 1];
            let half = 1i64 << (k - 1);
            let pad = (1i64 << k) - 1;
            let (width, height) = (grid.width() as i64 + pad, grid.height() as i64 + pad);
            let mut values = vec![0u8; (width * height) as usize];
            let mut any_free = vec![false; (width * height) as usize];
            for y in 0..height {
                for x in 0..width {
                    let (ix, iy) = (x - pad, y - pad);
                    let (mut v, mut f) = (0u8, false);
                    for (dx, dy) in [(0, 0), (half, 0), (0, half), (half, half)] {
                        if let Some(i) = below.index(ix + dx, iy + dy) {
                            v = v.max(below.values[i]);
                            f |= below.any_free[i];
                        }
                    }
                    values[(y * width + x) as usize] = v;
                    any_free[(y * width + x) as usize] = f;
                }
            }
            levels.push(Level { pad, width, height, values, any_free });
        }
        Pyramid { levels }
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Max of the base values over [ix, ix + 2^level) × [iy, iy + 2^level); 0 where that block
    /// misses the grid.
    #[inline]
    pub fn value(&self, level: usize, ix: i64, iy: i64) -> u8 {
        let l = &self.levels[level];
        l.index(ix, iy).map_or(0, |i| l.values[i])
    }

    /// True when the block [ix, ix + 2^level) × [iy, iy + 2^level) holds a cell the robot may
    /// stand on.
    #[inline]
    pub fn any_free(&self, level: usize, ix: i64, iy: i64) -> bool {
        let l = &self.levels[level];
        l.index(ix, iy).is_some_and(|i| l.any_free[i])
    }

    /// Sum over `cells` of [`Pyramid::value`] at `level`, shifted by (ox, oy): the upper bound of
    /// the block's score (exact at level 0).
    #[inline]
    pub fn sum(&self, level: usize, cells: &[[i32; 2]], ox: i64, oy: i64) -> u32 {
        let l = &self.levels[level];
        let (w, h) = (l.width, l.height);
        let (sx, sy) = (ox + l.pad, oy + l.pad);
        let mut total = 0u32;
        for c in cells {
            let (x, y) = (i64::from(c[0]) + sx, i64::from(c[1]) + sy);
            if x >= 0 && y >= 0 && x < w && y < h {
                total += u32::from(l.values[(y * w + x) as usize]);
            }
        }
        total
    }
}
