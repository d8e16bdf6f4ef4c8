//! Exact squared Euclidean distance transform in linear time: Felzenszwalb & Huttenlocher,
//! "Distance Transforms of Sampled Functions" (Theory of Computing 8, 2012), §2.1 — a 1-D lower
//! envelope of parabolas per row over the per-column distances. Replaces the thesis's square
//! growth (§7), which over-inflates diagonally by up to √2.

/// Squared distance meaning "no obstacle anywhere in reach".
pub const FAR: u32 = u32::MAX;

/// One parabola of a row's lower envelope: vertex q, height f = g(q)², `key` = f + q², and its
/// left bound as the fraction num / den (den > 0).
#[derive(Debug, Clone, Copy, Default)]
struct Parabola {
    vertex: i64,
    height: i64,
    key: i64,
    num: i64,
    den: i64,
}

/// Reusable buffers for [`squared_edt`], sized once per row length (no allocation per call
/// after that).
#[derive(Debug, Default)]
pub struct EdtScratch {
    envelope: Vec<Parabola>,
}

/// Squared distance (in cells², between cell centres) from each cell to the nearest cell with
/// `is_obstacle`. `edge_is_obstacle` puts virtual obstacles just outside the grid (the map edge
/// counts as unknown, so it inflates when unknown cells are obstacles). `out` is resized to
/// `width × height`.
///
/// Exact wherever the distance is ≤ `cap` cells; elsewhere the value is only known to exceed
/// cap² ([`FAR`] when no obstacle is near). The nearest obstacle of a cell within `cap` lies at
/// most `cap` rows away, so column distances above `cap` can be left out of the row envelopes —
/// the planner needs distances only up to safety distance + slow-down band, which saves most of
/// the row pass in open space. `u32::MAX` makes it exact everywhere.
pub fn squared_edt(
    width: usize,
    height: usize,
    is_obstacle: impl Fn(usize) -> bool,
    edge_is_obstacle: bool,
    cap: u32,
    out: &mut Vec<u32>,
    scratch: &mut EdtScratch,
) {
    out.clear();
    out.resize(width * height, FAR);
    if width == 0 || height == 0 {
        return;
    }
    // Column pass (F–H §2, the 1-D transform of a binary function): distance along the column
    // to the nearest obstacle, done row by row so memory is walked in order.
    let edge = if edge_is_obstacle { 0 } else { FAR };
    for iy in 0..height {
        let row = iy * width;
        for ix in 0..width {
            let below = if iy == 0 { edge } else { out[row - width + ix] };
            out[row + ix] = if is_obstacle(row + ix) { 0 } else { below.saturating_add(1) };
        }
    }
    for iy in (0..height).rev() {
        let row = iy * width;
        for ix in 0..width {
            let above = if iy + 1 == height { edge } else { out[row + width + ix] };
            let v = above.saturating_add(1);
            if v < out[row + ix] {
                out[row + ix] = v;
            }
        }
    }
    // Row pass: lower envelope of the parabolas (x − q)² + g(q)² (F–H Algorithm DT(f)), built
    // while walking the row, so no site list is needed. Everything is integer: the bounds are
    // kept as fractions and compared by cross-multiplication (no division in the loop; the
    // products stay below 2⁶³ for rows up to 10⁵ cells).
    let env = &mut scratch.envelope;
    env.clear();
    env.resize(width + 2, Parabola::default());
    for iy in 0..height {
        let row = &mut out[iy * width..(iy + 1) * width];
        let mut k = 0;
        if edge_is_obstacle {
            k = add_parabola(env, k, -1, 0);
        }
        for (ix, &g) in row.iter().enumerate() {
            if g <= cap && g != FAR {
                k = add_parabola(env, k, ix as i64, (g as i64) * (g as i64));
            }
        }
        if edge_is_obstacle {
            k = add_parabola(env, k, width as i64, 0);
        }
        if k == 0 {
            row.fill(FAR);
            continue;
        }
        let env = &env[..k];
        let mut j = 0;
        let mut p = env[0];
        for (x, cell) in (0i64..).zip(row.iter_mut()) {
            // Move right while the next parabola's left bound lies left of x.
            while let Some(next) = env.get(j + 1).filter(|n| n.num < x * n.den) {
                j += 1;
                p = *next;
            }
            let d = (x - p.vertex) * (x - p.vertex) + p.height;
            *cell = d.min(FAR as i64 - 1) as u32;
        }
    }
}

/// Adds the parabola with vertex `q` and height `f` to the envelope of `k` parabolas (sites
/// come in increasing `q`); returns the new count. Parabolas it hides are dropped (F–H eq. (4):
/// parabolas at q and v intersect at ((f_q + q²) − (f_v + v²)) / (2q − 2v)). The first
/// parabola's bound is −∞ and is never compared.
fn add_parabola(env: &mut [Parabola], mut k: usize, q: i64, f: i64) -> usize {
    let key = f + q * q;
    let (mut num, mut den) = (0, 1);
    while k > 0 {
        let top = env[k - 1];
        num = key - top.key;
        den = 2 * (q - top.vertex);
        // x ≤ bound(top) ⇔ num/den ≤ top.num/top.den, both denominators > 0.
        if k > 1 && num * top.den <= top.num * den {
            k -= 1;
        } else {
            break;
        }
    }
    env[k] = Parabola { vertex: q, height: f, key, num, den };
    k + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(width: usize, height: usize, obstacles: &[bool], edge: bool) -> Vec<u32> {
        let mut out = vec![FAR; width * height];
        for iy in 0..height as i64 {
            for ix in 0..width as i64 {
                let mut best = u64::MAX;
                for oy in -1..=height as i64 {
                    for ox in -1..=width as i64 {
                        let inside = ox >= 0 && oy >= 0 && ox < width as i64 && oy < height as i64;
                        let obstacle = if inside { obstacles[(oy as usize) * width + ox as usize] } else { edge };
                        if obstacle {
                            best = best.min(((ix - ox).pow(2) + (iy - oy).pow(2)) as u64);
                        }
                    }
                }
                if best != u64::MAX {
                    out[iy as usize * width + ix as usize] = best as u32;
                }
            }
        }
        out
    }

    #[test]
    fn matches_brute_force_on_pseudo_random_grids() {
        let mut seed = 12345u64;
        let mut scratch = EdtScratch::default();
        for (w, h, density) in [(17, 11, 5), (1, 9, 3), (23, 1, 4), (30, 30, 40), (13, 19, 100)] {
            let obstacles: Vec<bool> = (0..w * h)
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (seed >> 33).is_multiple_of(density)
                })
                .collect();
            for edge in [false, true] {
                let mut out = Vec::new();
                squared_edt(w, h, |i| obstacles[i], edge, FAR, &mut out, &mut scratch);
                let mut capped = Vec::new();
                squared_edt(w, h, |i| obstacles[i], edge, 3, &mut capped, &mut scratch);
                for (c, e) in capped.iter().zip(&out) {
                    assert!(if *e <= 9 { c == e } else { *c > 9 }, "capped {c} vs exact {e}");
                }
                assert_eq!(out, brute(w, h, &obstacles, edge), "{w}×{h} edge {edge}");
            }
        }
    }

    #[test]
    fn empty_grid_is_far() {
        let mut out = Vec::new();
        squared_edt(4, 3, |_| false, false, FAR, &mut out, &mut EdtScratch::default());
        assert!(out.iter().all(|&d| d == FAR));
    }
}
