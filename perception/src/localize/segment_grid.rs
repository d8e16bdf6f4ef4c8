//! Per-cell lookup of the wall segments that can be nearest (issue 18, speed): built once per
//! map, it answers [`super::Cloud::closest`] for a segment cloud with a handful of exact
//! point-to-segment distances instead of a k-d-tree search for the 4 nearest midpoints per
//! query (that search was most of ICP's time, measured with `perf` on the depot benchmark).
//!
//! Exactness: for a query `q` in a cell of centre `c` and half-diagonal `r`, the nearest segment
//! `s*` satisfies `d(c, s*) ≤ d(q, s*) + r ≤ d(q, s_min) + r ≤ d(c, s_min) + 2r`, where `s_min`
//! is the segment nearest `c`. So every segment within `d_min(c) + 2r` of the centre is kept as
//! a candidate and the nearest of them is the true nearest segment. Cells farther than
//! [`CUTOFF_M`] from every wall keep no list: those queries (a far first ICP correspondence, an
//! unknown object) go to the k-d tree as before.

/// Cells whose centre is within this (m) of a wall carry a candidate list: above ICP's
/// correspondence limit after its first iterations (0.5 m shrinking by 3 × the median), so
/// nearly every query of a converging match is answered here.
pub const CUTOFF_M: f64 = 0.2;
/// Cell size: a quarter of a map cell (a segment's length), within these (m). Smaller cells keep
/// fewer candidates (the margin is the cell's diagonal); on the depot's 5 cm grid 1.25 cm cells
/// measured only ~3 % faster than 2.5 cm ones (the walk is bound by cache misses, not count).
const MIN_CELL_M: f64 = 0.01;
const MAX_CELL_M: f64 = 0.025;
/// Largest grid (cells); a bigger map gets coarser cells.
const MAX_CELLS: usize = 16 << 20;

/// Candidate segment indices per cell, in compressed rows.
pub struct SegmentGrid {
    width: usize,
    height: usize,
    cell_m: f64,
    /// `map` coordinates of cell (0, 0)'s lower-left corner.
    min: [f64; 2],
    /// `starts[k]..starts[k + 1]` indexes `candidates` for cell `k`; an empty range is a far cell.
    starts: Vec<u32>,
    candidates: Vec<u32>,
}

impl std::fmt::Debug for SegmentGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SegmentGrid").field("width", &self.width).field("height", &self.height).field("cell_m", &self.cell_m).field("candidates", &self.candidates.len()).finish_non_exhaustive()
    }
}

impl SegmentGrid {
    /// The lookup for segments `points[i] ± halves[i]`; `None` when there are none or too many
    /// for `u32` indices.
    pub fn new(points: &[[f64; 2]], halves: &[[f64; 2]]) -> Option<SegmentGrid> {
        if points.is_empty() || points.len() != halves.len() || points.len() >= u32::MAX as usize {
            return None;
        }
        let segment_m = 2.0 * halves[0][0].hypot(halves[0][1]);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (p, h) in points.iter().zip(halves) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] - h[k].abs());
                hi[k] = hi[k].max(p[k] + h[k].abs());
            }
        }
        let mut cell_m = (segment_m / 4.0).clamp(MIN_CELL_M, MAX_CELL_M);
        let size = |cell: f64| {
            let margin = CUTOFF_M + 2.0 * cell;
            (((hi[0] - lo[0] + 2.0 * margin) / cell).ceil() as usize + 1, ((hi[1] - lo[1] + 2.0 * margin) / cell).ceil() as usize + 1)
        };
        while size(cell_m).0 * size(cell_m).1 > MAX_CELLS {
            cell_m *= 2.0;
        }
        let (width, height) = size(cell_m);
        let margin = CUTOFF_M + 2.0 * cell_m;
        let min = [lo[0] - margin, lo[1] - margin];
        let r = cell_m * std::f64::consts::FRAC_1_SQRT_2;
        let mut grid = SegmentGrid { width, height, cell_m, min, starts: Vec::new(), candidates: Vec::new() };
        // Pass 1: distance from each cell centre to its nearest segment (within the reach).
        let mut nearest = vec![f64::INFINITY; width * height];
        grid.each_cell_near(points, halves, CUTOFF_M + r, |_, k, d| nearest[k] = nearest[k].min(d));
        // Passes 2 and 3: count, then fill, the segments within d_min + 2r of far-enough cells.
        let keep = |k: usize, d: f64| nearest[k] <= CUTOFF_M && d <= nearest[k] + 2.0 * r + 1e-9;
        let mut counts = vec![0u32; width * height + 1];
        grid.each_cell_near(points, halves, CUTOFF_M + 3.0 * r, |_, k, d| counts[k + 1] += u32::from(keep(k, d)));
        for k in 1..counts.len() {
            counts[k] += counts[k - 1];
        }
        let total = counts[width * height] as usize;
        let mut fill = counts.clone();
        let mut candidates = vec![0u32; total];
        grid.each_cell_near(points, halves, CUTOFF_M + 3.0 * r, |i, k, d| {
            if keep(k, d) {
                candidates[fill[k] as usize] = i as u32;
                fill[k] += 1;
            }
        });
        grid.starts = counts;
        grid.candidates = candidates;
        Some(grid)
    }

    /// Calls `f(segment, cell, distance from the cell centre)` for every cell whose bounding box
    /// lies within `reach` (m) of each segment's bounding box.
    fn each_cell_near(&self, points: &[[f64; 2]], halves: &[[f64; 2]], reach: f64, mut f: impl FnMut(usize, usize, f64)) {
        let cells = (reach / self.cell_m).ceil() as i64 + 1;
        let (w, h) = (self.width as i64, self.height as i64);
        for (i, (p, half)) in points.iter().zip(halves).enumerate() {
            let (a, b) = ([p[0] - half[0], p[1] - half[1]], [p[0] + half[0], p[1] + half[1]]);
            let cx = |x: f64| ((x - self.min[0]) / self.cell_m).floor() as i64;
            let cy = |y: f64| ((y - self.min[1]) / self.cell_m).floor() as i64;
            let (x0, x1) = ((cx(a[0].min(b[0])) - cells).max(0), (cx(a[0].max(b[0])) + cells).min(w - 1));
            let (y0, y1) = ((cy(a[1].min(b[1])) - cells).max(0), (cy(a[1].max(b[1])) + cells).min(h - 1));
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let q = [self.min[0] + (ix as f64 + 0.5) * self.cell_m, self.min[1] + (iy as f64 + 0.5) * self.cell_m];
                    let d = segment_distance2(q, a, b).sqrt();
                    if d <= reach {
                        f(i, iy as usize * self.width + ix as usize, d);
                    }
                }
            }
        }
    }

    /// Every query for which [`SegmentGrid::candidates`] is `None` (outside the grid or in a far
    /// cell) is farther than this (m) from every segment: a far cell's centre is more than
    /// [`CUTOFF_M`] from them and the query within half a diagonal of it; the grid reaches
    /// beyond the segments by more than [`CUTOFF_M`].
    pub fn far_bound_m(&self) -> f64 {
        CUTOFF_M - self.cell_m * std::f64::consts::FRAC_1_SQRT_2
    }

    /// The candidate segments of the cell holding `q`; `None` outside the grid or in a far cell.
    #[inline]
    pub fn candidates(&self, q: [f64; 2]) -> Option<&[u32]> {
        let (fx, fy) = ((q[0] - self.min[0]) / self.cell_m, (q[1] - self.min[1]) / self.cell_m);
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.width as f64 && fy < self.height as f64) {
            return None;
        }
        let k = fy as usize * self.width + fx as usize;
        let (s, e) = (self.starts[k] as usize, self.starts[k + 1] as usize);
        (e > s).then(|| &self.candidates[s..e])
    }
}

/// Squared distance (m²) from `q` to the segment `a`–`b`.
pub fn segment_distance2(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
    let (qx, qy) = (q[0] - a[0], q[1] - a[1]);
    let l2 = ux * ux + uy * uy;
    let t = if l2 > 0.0 { ((qx * ux + qy * uy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (rx, ry) = (qx - t * ux, qy - t * uy);
    rx * rx + ry * ry
}
