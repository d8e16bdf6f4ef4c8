//! The precomputation grids of Hess et al. 2016, §V.C (Eq. 14–15): level k stores, per cell
//! (i, j), the maximum of the base grid over the block [i, i + 2^k) × [j, j + 2^k). A scan
//! placed with translation offset (ox, oy) and scored at level k with one lookup per point
//! therefore bounds, from above, the score of every offset in [ox, ox + 2^k) × [oy, oy + 2^k).
//! Every level is padded on all sides by [`REACH_CELLS`] (at least the widest block's reach,
//! 2^(depth−1) − 1 cells, which keeps the in-map part of blocks reaching over the map's low
//! edges), and all levels share one row stride: a scan's cells become one linear offset each,
//! valid on every level ([`Pyramid::offsets`]), and scoring a block is one add and one load per
//! point whenever the placed scan lies inside the stored grid, which with that padding is every
//! placement whose points lie within [`REACH_CELLS`] of the map (the whole-map search's hot loop,
//! issue 13: it spent most of its time in per-point bounds checks and index arithmetic). A
//! parallel "any free" grid bounds where the robot can stand.

use super::MatchGrid;

/// Padding (cells) on every side of every level: 128 cells are 6.4 m at the search's 5 cm, beyond
/// the URG-04LX's 5.6 m, so whole-map placements of a scan stay on the fast path. The cost is
/// memory only (zeros the lookups of a good placement never touch): 2.6 → 6.8 MB for the Nav2
/// depot's 604 × 307 cells and 7 levels.
pub const REACH_CELLS: i64 = 128;

/// One level: `width × height` cells starting at grid cell (−pad, −pad); every level of a
/// pyramid has the same pad, width and height.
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

/// The box a scan's cells span: [`Pyramid::sum_offsets`] takes the fast path when it fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellBox {
    /// Smallest x and y of the cells.
    pub min: [i32; 2],
    /// Largest x and y of the cells.
    pub max: [i32; 2],
}

impl CellBox {
    /// The box of `cells` (an empty slice gives an empty box that fits anywhere).
    pub fn of(cells: &[[i32; 2]]) -> CellBox {
        cells.iter().fold(CellBox { min: [i32::MAX; 2], max: [i32::MIN; 2] }, |b, c| CellBox { min: [b.min[0].min(c[0]), b.min[1].min(c[1])], max: [b.max[0].max(c[0]), b.max[1].max(c[1])] })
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
        let depth = depth.max(1);
        let pad = ((1i64 << (depth - 1)) - 1).max(REACH_CELLS);
        let (width, height) = (grid.width() as i64 + 2 * pad, grid.height() as i64 + 2 * pad);
        let cells = (width * height) as usize;
        let (mut values, mut any_free) = (vec![0u8; cells], vec![false; cells]);
        for iy in 0..grid.height() as i64 {
            let from = (iy * grid.width() as i64) as usize;
            let to = ((iy + pad) * width + pad) as usize;
            values[to..to + grid.width()].copy_from_slice(&grid.values()[from..from + grid.width()]);
            any_free[to..to + grid.width()].copy_from_slice(&grid.free()[from..from + grid.width()]);
        }
        let mut levels = vec![Level { pad, width, height, values, any_free }];
        for k in 1..depth {
            let below = &levels[k - 1];
            let half = 1usize << (k - 1);
            let (w, h) = (width as usize, height as usize);
            let (mut values, mut any_free) = (below.values.clone(), below.any_free.clone());
            // Same pad and stride on every level: the block at (x, y) is the max of the cells
            // (x, y), (x + half, y), (x, y + half), (x + half, y + half) of the level below, and a
            // cell past the stored grid counts as 0 / not free.
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    let right = x + half < w;
                    if right {
                        values[i] = values[i].max(below.values[i + half]);
                        any_free[i] |= below.any_free[i + half];
                    }
                    if y + half < h {
                        let j = i + half * w;
                        values[i] = values[i].max(below.values[j]);
                        any_free[i] |= below.any_free[j];
                        if right {
                            values[i] = values[i].max(below.values[j + half]);
                            any_free[i] |= below.any_free[j + half];
                        }
                    }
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

    /// The linear offset of each cell on every level (`cells` as [`Pyramid::sum`] takes them),
    /// for [`Pyramid::sum_offsets`].
    pub fn offsets(&self, cells: &[[i32; 2]], out: &mut Vec<i64>) {
        let stride = self.levels[0].width;
        out.extend(cells.iter().map(|c| i64::from(c[1]) * stride + i64::from(c[0])));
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

    /// [`Pyramid::sum`] with the cells also given as their `offsets` ([`Pyramid::offsets`]) and
    /// their `bounds`: when the shifted box lies inside the stored level, one load per point
    /// and no per-point bounds arithmetic; otherwise [`Pyramid::sum`]. Same result either way.
    #[inline]
    pub fn sum_offsets(&self, level: usize, cells: &[[i32; 2]], offsets: &[i64], bounds: &CellBox, ox: i64, oy: i64) -> u32 {
        let l = &self.levels[level];
        let (sx, sy) = (ox + l.pad, oy + l.pad);
        let inside = sx + i64::from(bounds.min[0]) >= 0 && sy + i64::from(bounds.min[1]) >= 0 && sx + i64::from(bounds.max[0]) < l.width && sy + i64::from(bounds.max[1]) < l.height;
        if !inside {
            return self.sum(level, cells, ox, oy);
        }
        // Every offset lands inside `values` (the box check above), so the slice index never
        // fails; it is kept (safe code) and costs one predicted compare.
        let base = sy * l.width + sx;
        offsets.iter().map(|&o| u32::from(l.values[(base + o) as usize])).sum()
    }

    /// [`Pyramid::sum_offsets`] at (ox, oy), (ox + half, oy), (ox, oy + half) and
    /// (ox + half, oy + half) in one pass over the points: the four children of a block that the
    /// branch and bound splits. Per point the four cells lie on two rows `half` apart (for the
    /// finest splits on the same cache lines), so one pass costs about what one child did.
    #[inline]
    pub fn sum_quad(&self, level: usize, cells: &[[i32; 2]], offsets: &[i64], bounds: &CellBox, (ox, oy): (i64, i64), half: i64) -> [u32; 4] {
        let l = &self.levels[level];
        let (sx, sy) = (ox + l.pad, oy + l.pad);
        let inside = sx + i64::from(bounds.min[0]) >= 0 && sy + i64::from(bounds.min[1]) >= 0 && sx + half + i64::from(bounds.max[0]) < l.width && sy + half + i64::from(bounds.max[1]) < l.height;
        if !inside {
            return [(0, 0), (half, 0), (0, half), (half, half)].map(|(dx, dy)| self.sum(level, cells, ox + dx, oy + dy));
        }
        let (base, right, up) = (sy * l.width + sx, half as usize, (half * l.width) as usize);
        let v = &l.values;
        let mut sums = [0u32; 4];
        for &o in offsets {
            // Inside the level (the box check above): the indices never fail.
            let i = (base + o) as usize;
            sums[0] += u32::from(v[i]);
            sums[1] += u32::from(v[i + right]);
            sums[2] += u32::from(v[i + up]);
            sums[3] += u32::from(v[i + up + right]);
        }
        sums
    }
}
