//! The map's walls as an occupancy bitmap plus a Euclidean distance field, for fast ray casting
//! (sphere tracing through free space, an exact cell walk near walls) and for clearance.
//!
//! Works in the grid frame (origin at the lower-left corner of cell (0, 0), axes along the
//! cells); `World` moves rays from `map` into it.

use shared_types::map::OccupancyGrid;

/// Cells at or above this value are walls (map_server trinary maps store 100; scale maps 1…99).
const OCCUPIED_FROM: i8 = 50;
/// Distance value marking a wall cell.
const WALL: f32 = -1.0;
/// Free-space skips shorter than this many cells are done as cell walks instead.
const SKIP_MIN_CELLS: f32 = 1.0;

/// Walls and the distance from every cell centre to the nearest wall cell centre.
#[derive(Debug, Clone)]
pub struct DistanceField {
    width: usize,
    height: usize,
    resolution: f64,
    inv_resolution: f64,
    /// Metres from the cell's centre to the nearest wall cell's centre (`f32::INFINITY` when the
    /// map has no wall); −1 for a wall cell. One array, so a ray step is one load.
    distance: Vec<f32>,
}

impl DistanceField {
    /// Builds the field (Felzenszwalb–Huttenlocher exact squared EDT, two 1-D passes).
    pub fn new(grid: &OccupancyGrid) -> DistanceField {
        let (w, h) = (grid.width, grid.height);
        let occupied: Vec<bool> = grid.cells.iter().map(|&c| c >= OCCUPIED_FROM).collect();
        let big = 1e20f64;
        let mut sq: Vec<f64> = occupied.iter().map(|&o| if o { 0.0 } else { big }).collect();
        let mut f = vec![0.0; w.max(h)];
        let mut out = vec![0.0; w.max(h)];
        for iy in 0..h {
            f[..w].copy_from_slice(&sq[iy * w..(iy + 1) * w]);
            edt_1d(&f[..w], &mut out[..w]);
            sq[iy * w..(iy + 1) * w].copy_from_slice(&out[..w]);
        }
        for ix in 0..w {
            for iy in 0..h {
                f[iy] = sq[iy * w + ix];
            }
            edt_1d(&f[..h], &mut out[..h]);
            for iy in 0..h {
                sq[iy * w + ix] = out[iy];
            }
        }
        let distance = sq
            .iter()
            .zip(&occupied)
            .map(|(&d, &wall)| match (wall, d >= big * 0.5) {
                (true, _) => WALL,
                (false, true) => f32::INFINITY,
                (false, false) => (d.sqrt() * grid.resolution) as f32,
            })
            .collect();
        DistanceField { width: w, height: h, resolution: grid.resolution, inv_resolution: 1.0 / grid.resolution, distance }
    }

    /// Edge length of a cell (m).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// True when the cell holding grid-frame point (x, y) is a wall; `None` off the grid.
    pub fn occupied_at(&self, x: f64, y: f64) -> Option<bool> {
        self.cell(x, y).map(|i| self.distance[i] == WALL)
    }

    /// Distance from grid-frame point (x, y) to the nearest wall cell, accurate to about one cell
    /// (m, ≥ 0; 0 inside a wall); `None` off the grid.
    pub fn clearance_at(&self, x: f64, y: f64) -> Option<f64> {
        let i = self.cell(x, y)?;
        if self.distance[i] == WALL {
            return Some(0.0);
        }
        // Centre-to-centre distance minus half a cell: the wall cell's near edge.
        Some((self.distance[i] as f64 - 0.5 * self.resolution).max(0.0))
    }

    #[inline]
    fn cell(&self, x: f64, y: f64) -> Option<usize> {
        let (cx, cy) = (x * self.inv_resolution, y * self.inv_resolution);
        if !(cx >= 0.0 && cy >= 0.0 && cx < self.width as f64 && cy < self.height as f64) {
            return None;
        }
        // Non-negative here, so truncation is floor.
        Some(cy as usize * self.width + cx as usize)
    }

    /// Distance along the unit ray (ox, oy) + t·(dx, dy) to the first wall cell, if one is met
    /// before `max_range` and before the ray leaves the grid. Exact for the cell geometry.
    pub fn cast(&self, ox: f64, oy: f64, dx: f64, dy: f64, max_range: f64) -> Option<f64> {
        let res = self.resolution;
        let mut t = 0.0;
        while t <= max_range {
            let (px, py) = (ox + t * dx, oy + t * dy);
            let i = self.cell(px, py)?;
            let d = self.distance[i];
            if d == WALL {
                return Some(t);
            }
            // Sphere tracing: from a point in this cell no wall is nearer than the centre's
            // distance less a cell diagonal, so the ray may jump that far.
            let skip = d - (1.5 * res) as f32;
            if skip > SKIP_MIN_CELLS * res as f32 {
                t += skip as f64;
                continue;
            }
            match self.walk(px, py, dx, dy, t, max_range) {
                Walk::Hit(t_hit) => return Some(t_hit),
                Walk::Left => return None,
                Walk::Open(t_next) => t = t_next,
            }
        }
        None
    }

    /// Amanatides–Woo cell walk from the point at ray parameter `t0` until a wall, the grid's
    /// edge, `max_range`, or a cell with room for a skip.
    fn walk(&self, px: f64, py: f64, dx: f64, dy: f64, t0: f64, max_range: f64) -> Walk {
        let res = self.resolution;
        let (mut cx, mut cy) = ((px * self.inv_resolution).floor() as i64, (py * self.inv_resolution).floor() as i64);
        let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
        let next_x = if dx > 0.0 { (cx + 1) as f64 * res } else { cx as f64 * res };
        let next_y = if dy > 0.0 { (cy + 1) as f64 * res } else { cy as f64 * res };
        let mut t_max_x = if dx != 0.0 { t0 + (next_x - px) / dx } else { f64::INFINITY };
        let mut t_max_y = if dy != 0.0 { t0 + (next_y - py) / dy } else { f64::INFINITY };
        let t_delta_x = if dx != 0.0 { res / dx.abs() } else { f64::INFINITY };
        let t_delta_y = if dy != 0.0 { res / dy.abs() } else { f64::INFINITY };
        loop {
            let t_enter = if t_max_x < t_max_y {
                cx += step_x;
                let t = t_max_x;
                t_max_x += t_delta_x;
                t
            } else {
                cy += step_y;
                let t = t_max_y;
                t_max_y += t_delta_y;
                t
            };
            if t_enter > max_range {
                return Walk::Open(f64::INFINITY);
            }
            if cx < 0 || cy < 0 || cx as usize >= self.width || cy as usize >= self.height {
                return Walk::Left;
            }
            let i = cy as usize * self.width + cx as usize;
            let d = self.distance[i];
            if d == WALL {
                return Walk::Hit(t_enter);
            }
            if d - (1.5 * res) as f32 > SKIP_MIN_CELLS * res as f32 {
                // Resume sphere tracing from inside this cell (a hair past its edge).
                return Walk::Open(t_enter + 1e-9);
            }
        }
    }
}

enum Walk {
    Hit(f64),
    Left,
    Open(f64),
}

/// 1-D squared distance transform of sampled function `f` (Felzenszwalb & Huttenlocher 2012).
fn edt_1d(f: &[f64], d: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
                break;
            }
        }
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *out = (q as f64 - p as f64).powi(2) + f[p];
    }
}
