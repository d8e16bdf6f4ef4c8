//! From the cell path to an even, smooth polyline that never enters the inflated band.
//!
//! Three steps, every segment checked against the grid (exact cell traversal, Amanatides & Woo,
//! "A Fast Voxel Traversal Algorithm", Eurographics 1987; corner crossings count both cells):
//! 1. string pulling: the farthest visible point of the cell path, kept a margin away from the
//!    band so step 2 has room to round corners;
//! 2. the thesis's gradient smoothing (§7: each point pulled half-way towards the midpoint of its
//!    neighbours, end points fixed), a move kept only when the point and both its segments stay
//!    clear;
//! 3. resampling to even spacing (coarser when the path would not fit the payload, never cut).
//!
//! Coordinates are grid units: cell (ix, iy) covers [ix, ix+1) × [iy, iy+1).

/// A read-only view of what the path may touch.
#[derive(Debug, Clone, Copy)]
pub struct Clearance<'a> {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Per-cell flags (`field::BLOCKED`).
    pub flags: &'a [u8],
    /// Squared distance to the nearest obstacle, cells².
    pub clear_sq: &'a [u32],
}

/// A point in grid units.
pub type GridPoint = (f64, f64);

/// ⌊v⌋ as an integer without a libm call (baseline x86-64 has no SSE4.1 `roundsd`, and this
/// sits in the innermost loop of every segment check). Saturates far outside any grid.
pub fn floor(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v { t - 1 } else { t }
}

impl Clearance<'_> {
    /// True when (ix, iy) is on the grid, not blocked, and at least √`min_sq` cells from obstacles.
    pub fn cell_ok(&self, ix: i64, iy: i64, min_sq: u32) -> bool {
        if ix < 0 || iy < 0 || ix as usize >= self.width || iy as usize >= self.height {
            return false;
        }
        let i = iy as usize * self.width + ix as usize;
        self.flags[i] & super::field::BLOCKED == 0 && self.clear_sq[i] >= min_sq
    }

    /// True when the point's cell is ok.
    pub fn point_ok(&self, p: GridPoint, min_sq: u32) -> bool {
        self.cell_ok(floor(p.0), floor(p.1), min_sq)
    }

    /// True when every cell the segment a→b passes through is ok.
    pub fn segment_ok(&self, a: GridPoint, b: GridPoint, min_sq: u32) -> bool {
        let (mut ix, mut iy) = (floor(a.0), floor(a.1));
        let (ex, ey) = (floor(b.0), floor(b.1));
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
        let delta_x = if dx != 0.0 { 1.0 / dx.abs() } else { f64::INFINITY };
        let delta_y = if dy != 0.0 { 1.0 / dy.abs() } else { f64::INFINITY };
        let boundary = |i: i64, step: i64| (i + i64::from(step > 0)) as f64;
        let mut t_x = if dx != 0.0 { (boundary(ix, step_x) - a.0) / dx } else { f64::INFINITY };
        let mut t_y = if dy != 0.0 { (boundary(iy, step_y) - a.1) / dy } else { f64::INFINITY };
        let steps = (ex - ix).abs() + (ey - iy).abs() + 2;
        for _ in 0..=steps {
            if !self.cell_ok(ix, iy, min_sq) {
                return false;
            }
            if (ix, iy) == (ex, ey) || (t_x > 1.0 && t_y > 1.0) {
                return true;
            }
            const TIE: f64 = 1e-9;
            if (t_x - t_y).abs() < TIE {
                // Through a cell corner: both side cells touch the segment's neighbourhood.
                if !self.cell_ok(ix + step_x, iy, min_sq) || !self.cell_ok(ix, iy + step_y, min_sq) {
                    return false;
                }
                ix += step_x;
                iy += step_y;
                t_x += delta_x;
                t_y += delta_y;
            } else if t_x < t_y {
                ix += step_x;
                t_x += delta_x;
            } else {
                iy += step_y;
                t_y += delta_y;
            }
        }
        self.cell_ok(ex, ey, min_sq)
    }
}

/// String pulling over `path` (consecutive points must be clear at `safe_sq`, as a cell path is):
/// keeps the farthest point visible at `preferred_sq`, falling back to the next point when even
/// that is not visible. Exponential then binary search per anchor keeps long paths cheap.
pub fn pull_string(view: &Clearance, path: &[GridPoint], preferred_sq: u32, out: &mut Vec<GridPoint>) {
    out.clear();
    let Some(&first) = path.first() else { return };
    out.push(first);
    let last = path.len() - 1;
    let mut anchor = 0;
    while anchor < last {
        let visible = |j: usize| view.segment_ok(path[anchor], path[j], preferred_sq);
        let mut good = anchor + 1;
        let mut bad = None;
        let mut step = 2;
        while good < last {
            let probe = (anchor + step).min(last);
            if visible(probe) {
                good = probe;
                step *= 2;
            } else {
                bad = Some(probe);
                break;
            }
        }
        if let Some(mut bad) = bad {
            while bad - good > 1 {
                let mid = good + (bad - good) / 2;
                if visible(mid) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
        }
        out.push(path[good]);
        anchor = good;
    }
}

/// Length of a polyline.
pub fn polyline_length(points: &[GridPoint]) -> f64 {
    points.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).sum()
}

/// Resamples `points` to `count` ≥ 2 points evenly spaced along the arc length.
pub fn resample_count(points: &[GridPoint], count: usize, out: &mut Vec<GridPoint>) {
    out.clear();
    let (Some(&first), Some(&last)) = (points.first(), points.last()) else { return };
    let total = polyline_length(points);
    let count = count.max(2);
    out.push(first);
    let mut seg = 0;
    let mut seg_start = 0.0;
    for k in 1..count - 1 {
        let s = total * k as f64 / (count - 1) as f64;
        while seg + 2 < points.len() {
            let len = (points[seg + 1].0 - points[seg].0).hypot(points[seg + 1].1 - points[seg].1);
            if seg_start + len >= s {
                break;
            }
            seg_start += len;
            seg += 1;
        }
        let (a, b) = (points[seg], points[seg + 1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        let u = if len > 0.0 { ((s - seg_start) / len).clamp(0.0, 1.0) } else { 0.0 };
        out.push((a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1)));
    }
    out.push(last);
}

/// Thesis §7 gradient smoothing (weight 0.5), in place; keeps every point and segment clear at
/// `safe_sq` (a move that would not is skipped for that iteration).
pub fn smooth(view: &Clearance, points: &mut [GridPoint], iterations: usize, safe_sq: u32) {
    const WEIGHT: f64 = 0.5;
    let n = points.len();
    if n < 3 {
        return;
    }
    // Converged when no point moves more than this (grid units) in an iteration.
    const SETTLED: f64 = 0.01;
    for _ in 0..iterations {
        let mut moved = false;
        for i in 1..n - 1 {
            let (prev, here, next) = (points[i - 1], points[i], points[i + 1]);
            let target = ((prev.0 + next.0) * 0.5, (prev.1 + next.1) * 0.5);
            let q = (here.0 + WEIGHT * (target.0 - here.0), here.1 + WEIGHT * (target.1 - here.1));
            let step = (q.0 - here.0).abs() + (q.1 - here.1).abs();
            if step < 1e-9 {
                continue;
            }
            if view.point_ok(q, safe_sq) && view.segment_ok(prev, q, safe_sq) && view.segment_ok(q, next, safe_sq) {
                points[i] = q;
                moved |= step > SETTLED;
            }
        }
        if !moved {
            return;
        }
    }
}

/// Resamples `smoothed` at `spacing` into `out`, with at most `capacity` points: the spacing grows
/// until the path fits. A resampled chord that would cut a corner into the band gets the polyline's
/// own vertices inserted, so every output segment lies on checked ground. Returns false when no
/// spacing fits (a polyline with more corners than the capacity).
pub fn resample_clear(
    view: &Clearance,
    smoothed: &[GridPoint],
    spacing: f64,
    capacity: usize,
    safe_sq: u32,
    scratch: &mut Vec<GridPoint>,
    out: &mut Vec<GridPoint>,
) -> bool {
    let length = polyline_length(smoothed);
    let mut count = ((length / spacing).ceil() as usize + 1).max(3).min(capacity);
    for _ in 0..64 {
        resample_count(smoothed, count, scratch);
        out.clear();
        // Walk both polylines by arc length to find the vertices between two resampled points.
        let mut vertex = 1;
        let mut vertex_s = polyline_length(&smoothed[..2.min(smoothed.len())]);
        let step = length / (count - 1) as f64;
        for (k, &p) in scratch.iter().enumerate() {
            if k > 0 {
                let s_here = step * k as f64;
                let chord_ok = view.segment_ok(scratch[k - 1], p, safe_sq);
                // Vertices strictly between the previous resampled point and this one.
                while vertex + 1 < smoothed.len() && vertex_s < s_here {
                    if !chord_ok {
                        out.push(smoothed[vertex]);
                    }
                    vertex += 1;
                    vertex_s += (smoothed[vertex].0 - smoothed[vertex - 1].0).hypot(smoothed[vertex].1 - smoothed[vertex - 1].1);
                }
            }
            out.push(p);
        }
        if out.len() <= capacity {
            return true;
        }
        let over = out.len() - capacity;
        if count <= 3 + over {
            return false;
        }
        count -= over;
    }
    false
}
