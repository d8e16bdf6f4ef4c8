//! Pre-alignment before ICP when the guess is far (issue 18): a coarse-to-fine correlative search
//! over x, y and θ around the guess on a precomputed field of truncated squared distances to the
//! map's walls (Olson, "Real-Time Correlative Scan Matching", ICRA 2009, §III; Cartographer's
//! real-time correlative matcher before its Ceres refinement, Hess et al. 2016 §IV).
//!
//! ICP from a guess 10 cm and 5° off pairs the far points with the wrong staircase steps of a
//! 5 cm grid and settles 5–10 cm off (the gate rejects those). The search scores every pose of a
//! lattice with the whole scan, so it is not led astray by the first correspondences; ICP then
//! starts inside its basin. The field is built from the same wall segments ICP measures to (edges
//! of occupied cells facing free ones), so unknown cells neither attract nor repel here either.

use shared_types::Pose2;

use super::min_pyramid::MinPyramid;
use super::segment_grid::segment_distance2;
use super::Cloud;

mod bnb;

/// Distances beyond this (m) cost as much as this: a point on an unknown object or a wall the
/// map lacks adds a constant, whatever the pose, and cannot pull the search.
const CAP_M: f64 = 0.1;
/// The field's cell is half the map's, within these (m): fine enough that the nearest-cell
/// lookup errs by less than ICP's basin, coarse enough that a 30 m × 15 m map stays ~1.4 MB.
const MIN_CELL_M: f64 = 0.01;
const MAX_CELL_M: f64 = 0.025;
/// Pooling radius of the coarse level (m, rounded to whole cells; its lattice step is twice
/// this) and the coarse rotation step (rad).
const COARSE_STEP_M: f64 = 0.025;
const COARSE_STEP_RAD: f64 = 0.0175;
/// The fine level searches ± one coarse step around each of the best coarse poses, in cells and
/// in quarters of the coarse rotation step …
const FINE_TURNS: i32 = 4;
/// … around this many of them (the best coarse turns): a lower bound ranks the true turn among
/// the first few, not always first.
const FINE_CANDIDATES: usize = 3;
/// At most this many scan points score a pose (every k-th of the scan): the search only has to
/// land within ICP's basin, which ~100 points spread over the scan decide as well as 400.
const MAX_POINTS: usize = 120;
/// Largest field (cells); a bigger map gets coarser cells.
const MAX_CELLS: usize = 32 << 20;
/// Levels of the branch and bound's lower bounds: blocks of up to 16 × 16 coarse shifts
/// (0.8 m at 5 cm), one root block for the default ±0.35 m window (15 × 15 shifts).
const PYRAMID_DEPTH: usize = 5;
/// Levels of the fine level's bounds: blocks of up to 16 × 16 single-cell shifts, one root block
/// for its ± one coarse step (at most 13 × 13 shifts, on a 1 cm map).
const FINE_PYRAMID_DEPTH: usize = 5;

/// How far from the guess the search looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchWindow {
    /// Half-width of the square of translations (m).
    pub half_xy_m: f64,
    /// Half-width of the headings (rad).
    pub half_theta_rad: f64,
}

impl Default for SearchWindow {
    /// ±0.35 m, ±16°: a guess 30 cm and 15° off (the benchmark's `--perturb 0.3,15`) with
    /// margin; it replaced the turned ICP retries of [`super::Localizer`] (issue 18, speed).
    fn default() -> SearchWindow {
        SearchWindow { half_xy_m: 0.35, half_theta_rad: 16f64.to_radians() }
    }
}

/// Truncated squared distance to the nearest wall segment per cell, scaled to `u16`
/// (`u16::MAX` = [`CAP_M`]² or farther), over the map's extent.
pub struct DistanceGrid {
    width: usize,
    height: usize,
    cell_m: f64,
    /// `map` coordinates of cell (0, 0)'s lower-left corner.
    min: [f64; 2],
    cost: Vec<u16>,
    /// `cost`'s minimum over the (2 `pool` + 1)² cells around each cell: a lower bound of the
    /// cost of a point anywhere within `pool` cells, for the coarse lattice.
    pooled: Vec<u16>,
    /// Pooling radius (cells): the exact level's coarse step, ~2.5 cm.
    pool: i64,
    /// Lower bounds of `pooled` over blocks of coarse lattice shifts (the branch and bound).
    pyramid: MinPyramid,
    /// Lower bounds of `cost` over blocks of single-cell shifts (the fine level's).
    fine_pyramid: MinPyramid,
}

/// One coarse turn's best lattice shift: pooled score, turn (coarse steps), shift (cells).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Coarse {
    score: u64,
    t: i32,
    dx: i64,
    dy: i64,
}

impl Coarse {
    /// Lower score first, then the smaller turn, then the negative one (the order the turns
    /// were scored in, which a stable sort kept).
    fn rank(&self) -> (u64, u32, i32) {
        (self.score, self.t.unsigned_abs(), self.t)
    }
}

impl std::fmt::Debug for DistanceGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DistanceGrid").field("width", &self.width).field("height", &self.height).field("cell_m", &self.cell_m).finish_non_exhaustive()
    }
}

/// The search's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aligned {
    /// The lattice pose with the lowest cost (`map_from_base`).
    pub pose: Pose2,
    /// Its mean truncated squared distance (m²) over the scoring points.
    pub cost: f64,
    /// The guess's, on the same points and field (m²).
    pub guess_cost: f64,
}

impl DistanceGrid {
    /// The field of `map`'s wall segments (its points, as zero-length segments, for a plain
    /// cloud), with cells of half the map grid's (a segment's length) within 1–2.5 cm.
    pub fn new(map: &Cloud) -> DistanceGrid {
        let map_resolution_m = map.half_segments().first().map_or(2.0 * MIN_CELL_M, |h| 2.0 * h[0].hypot(h[1]));
        let points = map.points();
        let halves = map.half_segments();
        let half = |i: usize| halves.get(i).copied().unwrap_or([0.0, 0.0]);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (i, p) in points.iter().enumerate() {
            let h = half(i);
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] - h[k].abs());
                hi[k] = hi[k].max(p[k] + h[k].abs());
            }
        }
        let mut cell_m = (map_resolution_m / 2.0).clamp(MIN_CELL_M, MAX_CELL_M);
        let margin = CAP_M + cell_m;
        let size = |cell: f64| (((hi[0] - lo[0] + 2.0 * margin) / cell).ceil() as usize + 1, ((hi[1] - lo[1] + 2.0 * margin) / cell).ceil() as usize + 1);
        while size(cell_m).0 * size(cell_m).1 > MAX_CELLS {
            cell_m *= 2.0;
        }
        let (width, height) = size(cell_m);
        let min = [lo[0] - margin, lo[1] - margin];
        let mut d2 = vec![CAP_M * CAP_M; width * height];
        let reach = (CAP_M / cell_m).ceil() as i64 + 1;
        for (i, p) in points.iter().enumerate() {
            let h = half(i);
            let (a, b) = ([p[0] - h[0], p[1] - h[1]], [p[0] + h[0], p[1] + h[1]]);
            let cx = |x: f64| ((x - min[0]) / cell_m).floor() as i64;
            let cy = |y: f64| ((y - min[1]) / cell_m).floor() as i64;
            let (x0, x1) = ((cx(a[0].min(b[0])) - reach).max(0), (cx(a[0].max(b[0])) + reach).min(width as i64 - 1));
            let (y0, y1) = ((cy(a[1].min(b[1])) - reach).max(0), (cy(a[1].max(b[1])) + reach).min(height as i64 - 1));
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let q = [min[0] + (ix as f64 + 0.5) * cell_m, min[1] + (iy as f64 + 0.5) * cell_m];
                    let k = iy as usize * width + ix as usize;
                    d2[k] = d2[k].min(segment_distance2(q, a, b));
                }
            }
        }
        let scale = f64::from(u16::MAX) / (CAP_M * CAP_M);
        let cost: Vec<u16> = d2.iter().map(|&v| (v.min(CAP_M * CAP_M) * scale).round() as u16).collect();
        let pool = ((COARSE_STEP_M / cell_m).round() as i64).max(1);
        let pooled = min_pool(&cost, width, height, pool as usize);
        let pyramid = MinPyramid::new(&cost, width, height, pool as usize, 2 * pool as usize, PYRAMID_DEPTH);
        let fine_pyramid = MinPyramid::new(&cost, width, height, 0, 1, FINE_PYRAMID_DEPTH);
        DistanceGrid { width, height, cell_m, min, cost, pooled, pool, pyramid, fine_pyramid }
    }

    /// The cell size (m).
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Truncated squared distance (m²) at the `map` point (x, y): of the nearest cell centre.
    pub fn cost_at(&self, x: f64, y: f64) -> f64 {
        let (ix, iy) = (((x - self.min[0]) / self.cell_m).floor(), ((y - self.min[1]) / self.cell_m).floor());
        if ix < 0.0 || iy < 0.0 || ix >= self.width as f64 || iy >= self.height as f64 {
            return CAP_M * CAP_M;
        }
        f64::from(self.cost[iy as usize * self.width + ix as usize]) * CAP_M * CAP_M / f64::from(u16::MAX)
    }

    /// The pose of lowest cost within `window` of `guess` for `points_in_base`: a coarse lattice
    /// (5 cm, 1°) scored on the min-pooled field, whose score bounds every shift of its 5 cm
    /// block from below, so a coarse step twice as wide as the exact one loses nothing that
    /// the block holds; then, around the [`FINE_CANDIDATES`] best coarse poses, the exact field
    /// at its cell and a quarter of the rotation step. `None` with fewer than 3 points.
    /// The coarse level is searched by branch and bound ([`MinPyramid`]), which finds the same
    /// best coarse poses as scoring every lattice pose ([`DistanceGrid::align_exhaustive`]) with
    /// a fraction of the lookups. Allocates (a few small vectors).
    pub fn align(&self, points_in_base: &[[f64; 2]], guess: Pose2, window: SearchWindow) -> Option<Aligned> {
        self.align_with(points_in_base, guess, window, true)
    }

    /// [`DistanceGrid::align`] scoring every coarse lattice pose: the reference the branch and
    /// bound must reproduce exactly (tests, benchmarks).
    pub fn align_exhaustive(&self, points_in_base: &[[f64; 2]], guess: Pose2, window: SearchWindow) -> Option<Aligned> {
        self.align_with(points_in_base, guess, window, false)
    }

    fn align_with(&self, points_in_base: &[[f64; 2]], guess: Pose2, window: SearchWindow, bound: bool) -> Option<Aligned> {
        if points_in_base.len() < 3 || !guess.is_finite() {
            return None;
        }
        let stride = points_in_base.len().div_ceil(MAX_POINTS);
        let points: Vec<[f64; 2]> = points_in_base.iter().step_by(stride).copied().collect();
        let step = 2 * self.pool;
        let reach = ((window.half_xy_m / self.cell_m).ceil() as i64 + step - 1) / step * step;
        let turns = (window.half_theta_rad / COARSE_STEP_RAD).ceil() as i32;
        let mut scratch = Vec::with_capacity(points.len());
        // The best pooled (lower-bound) score per coarse turn; the few best turns are refined.
        let coarse = if bound {
            self.coarse_bnb(&points, guess, turns, reach, step)
        } else {
            let mut coarse: Vec<Coarse> = Vec::with_capacity(2 * turns as usize + 1);
            for t in -turns..=turns {
                self.place(&points, guess, f64::from(t) * COARSE_STEP_RAD, &mut scratch);
                let (score, dx, dy) = self.best_shift(&self.pooled, &scratch, reach, step, (0, 0));
                coarse.push(Coarse { score, t, dx, dy });
            }
            coarse.sort_by_key(Coarse::rank);
            coarse.truncate(FINE_CANDIDATES);
            coarse
        };
        // The fine turns in scan order are indexed ci · (2 FINE_TURNS + 1) + t + FINE_TURNS; the
        // branch and bound visits each candidate's own turn first (t = 0, the likely best: a
        // tight threshold for the rest) and keeps the scan's answer: the lowest score, among
        // equal ones the first in scan order.
        let per_candidate = 2 * FINE_TURNS as usize + 1;
        let mut order: Vec<(i32, usize, i32)> = (0..coarse.len()).flat_map(|ci| (-FINE_TURNS..=FINE_TURNS).map(move |t| (t.abs(), ci, t))).collect();
        if bound {
            order.sort_unstable();
        }
        let mut best = (u64::MAX, 0.0, 0i64, 0i64, usize::MAX);
        let mut stack = Vec::new();
        for &(_, ci, t) in &order {
            let c = &coarse[ci];
            let index = ci * per_candidate + (t + FINE_TURNS) as usize;
            let turn = f64::from(c.t) * COARSE_STEP_RAD + f64::from(t) * COARSE_STEP_RAD / f64::from(FINE_TURNS);
            self.place(&points, guess, turn, &mut scratch);
            let found = if bound {
                // A turn scanned before the best so far wins a tie; one scanned after must beat it.
                let threshold = if index < best.4 { Some(best.0) } else { best.0.checked_sub(1) };
                threshold.and_then(|threshold| self.fine_bnb(&scratch, threshold, step, (c.dx, c.dy), &mut stack))
            } else {
                Some(self.best_shift(&self.cost, &scratch, step, 1, (c.dx, c.dy)))
            };
            if let Some((score, dx, dy)) = found.filter(|f| f.0 < best.0 || (f.0 == best.0 && index < best.4)) {
                best = (score, turn, dx, dy, index);
            }
        }
        let (score, turn, dx, dy, _) = best;
        // A shift of whole cells from where the guess's rotated points fell.
        let pose = Pose2::new(guess.x + dx as f64 * self.cell_m, guess.y + dy as f64 * self.cell_m, shared_types::geometry::wrap_angle(guess.theta + turn));
        let unit = CAP_M * CAP_M / f64::from(u16::MAX) / points.len() as f64;
        self.place(&points, guess, 0.0, &mut scratch);
        let guess_cost = Self::cells_cost(&self.cost, self.width, self.height, &scratch, 0, 0) as f64 * unit;
        Some(Aligned { pose, cost: score as f64 * unit, guess_cost })
    }

    /// Cell indices (x, y) of the points placed by `guess` turned by `turn` (off-grid cells stay
    /// as they are: [`DistanceGrid::cells_cost`] charges them the cap).
    fn place(&self, points: &[[f64; 2]], guess: Pose2, turn: f64, out: &mut Vec<(i64, i64)>) {
        out.clear();
        let pose = Pose2::new(guess.x, guess.y, guess.theta + turn);
        for p in points {
            let (x, y) = pose.transform_point(p[0], p[1]);
            out.push((floor_i64((x - self.min[0]) / self.cell_m), floor_i64((y - self.min[1]) / self.cell_m)));
        }
    }

    /// The lowest summed cost over the shifts `centre ± reach` in steps of `step` cells.
    fn best_shift(&self, field: &[u16], cells: &[(i64, i64)], reach: i64, step: i64, centre: (i64, i64)) -> (u64, i64, i64) {
        let mut best = (u64::MAX, centre.0, centre.1);
        let mut dy = centre.1 - reach;
        while dy <= centre.1 + reach {
            let mut dx = centre.0 - reach;
            while dx <= centre.0 + reach {
                let score = Self::cells_cost(field, self.width, self.height, cells, dx, dy);
                // Ties go to the shift nearest the guess: the lattice order would otherwise pick
                // the lower-left of a flat valley.
                if score < best.0 || (score == best.0 && dx * dx + dy * dy < best.1 * best.1 + best.2 * best.2) {
                    best = (score, dx, dy);
                }
                dx += step;
            }
            dy += step;
        }
        best
    }

    fn cells_cost(field: &[u16], width: usize, height: usize, cells: &[(i64, i64)], dx: i64, dy: i64) -> u64 {
        let (w, h) = (width as i64, height as i64);
        cells
            .iter()
            .map(|&(x, y)| {
                let (x, y) = (x + dx, y + dy);
                if x < 0 || y < 0 || x >= w || y >= h {
                    u64::from(u16::MAX)
                } else {
                    u64::from(field[(y * w + x) as usize])
                }
            })
            .sum()
    }
}

/// `v.floor() as i64` without the call to libm's `floor` (x86-64's baseline has no rounding
/// instruction): a tenth of the search's instructions went there (callgrind). Same value for
/// every `f64`, NaN and infinities included (the cast saturates).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Minimum of `field` over the (2r + 1)² cells around each cell (separable: rows, then columns).
fn min_pool(field: &[u16], width: usize, height: usize, r: usize) -> Vec<u16> {
    let mut rows = vec![u16::MAX; field.len()];
    for y in 0..height {
        let row = &field[y * width..(y + 1) * width];
        for x in 0..width {
            let (a, b) = (x.saturating_sub(r), (x + r).min(width - 1));
            rows[y * width + x] = row[a..=b].iter().copied().min().unwrap_or(u16::MAX);
        }
    }
    let mut out = vec![u16::MAX; field.len()];
    for y in 0..height {
        let (a, b) = (y.saturating_sub(r), (y + r).min(height - 1));
        for x in 0..width {
            out[y * width + x] = (a..=b).map(|k| rows[k * width + x]).min().unwrap_or(u16::MAX);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::floor_i64;

    #[test]
    fn floor_without_libm_matches_floor() {
        let values = [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999_999, -2.000_001, 1e-300, -1e-300, 123_456.75, -123_456.75, 1e19, -1e19, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        for v in values {
            assert_eq!(floor_i64(v), v.floor() as i64, "floor of {v}");
        }
    }
}
