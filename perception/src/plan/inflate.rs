//! Stage 1, inflation: the exact EDT of map + overlay obstacles (Felzenszwalb–Huttenlocher, see
//! `edt.rs`); a cell is BLOCKED when its centre is closer than the safety distance to an
//! obstacle cell's centre, or when it is on the grid border (so the field never steps off).
//!
//! After an overlay change only a window is recomputed: cells farther than the EDT cap from
//! every changed cell keep their values, and a cell within the cap sees only obstacles within
//! the cap, so the window's EDT over the window grown by the cap is exact where it matters.

use super::edt::squared_edt;
use super::field::BLOCKED;
use super::planner::{Planner, OVERLAY_OBSTACLE, STATIC_OBSTACLE};

const OBSTACLE: u8 = STATIC_OBSTACLE | OVERLAY_OBSTACLE;

impl Planner {
    /// Stage 1, from scratch over the whole grid.
    pub fn rebuild_inflation(&mut self) {
        let (w, h) = (self.frame.width, self.frame.height);
        let flags = &self.flags;
        let edge = self.settings.unknown_is_obstacle();
        squared_edt(w, h, |i| flags[i] & OBSTACLE != 0, edge, self.edt_cap, &mut self.clear_sq, &mut self.edt);
        let safe = self.safe_sq;
        for (f, &d) in self.flags.iter_mut().zip(&self.clear_sq) {
            *f = (*f & !BLOCKED) | if d < safe { BLOCKED } else { 0 };
        }
        for ix in 0..w {
            self.flags[ix] |= BLOCKED;
            self.flags[(h - 1) * w + ix] |= BLOCKED;
        }
        for iy in 0..h {
            self.flags[iy * w] |= BLOCKED;
            self.flags[iy * w + w - 1] |= BLOCKED;
        }
        self.changed.clear();
        self.needs_full = false;
        self.field.invalidate();
    }

    /// Stage 1, brought up to date: nothing when nothing changed, a window around the changed
    /// overlay cells when that is small, else [`Planner::rebuild_inflation`]. Any change
    /// restarts the field.
    pub fn update_inflation(&mut self) {
        if self.needs_full {
            self.rebuild_inflation();
            return;
        }
        if self.changed.is_empty() {
            return;
        }
        let (w, h) = (self.frame.width, self.frame.height);
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &i in &self.changed {
            let (x, y) = (i % w, i / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        let cap = self.edt_cap as usize;
        let grow = |lo: usize, hi: usize, n: usize| (lo.saturating_sub(cap), (hi + cap).min(n - 1));
        // W: the cells that may change; R: W plus every obstacle that can be within the cap of W.
        let ((wx0, wx1), (wy0, wy1)) = (grow(x0, x1, w), grow(y0, y1, h));
        let ((rx0, rx1), (ry0, ry1)) = (grow(wx0, wx1, w), grow(wy0, wy1, h));
        let (rw, rh) = (rx1 - rx0 + 1, ry1 - ry0 + 1);
        if 2 * rw * rh > w * h {
            self.rebuild_inflation();
            return;
        }
        // The window's obstacles, copied row by row (cheaper than index arithmetic per cell).
        self.window_obstacle.clear();
        for iy in ry0..=ry1 {
            let row = &self.flags[iy * w + rx0..=iy * w + rx1];
            self.window_obstacle.extend(row.iter().map(|&f| f & OBSTACLE != 0));
        }
        let obstacle = &self.window_obstacle;
        squared_edt(rw, rh, |i| obstacle[i], false, self.edt_cap, &mut self.window_sq, &mut self.edt);
        let edge = self.settings.unknown_is_obstacle();
        let safe = self.safe_sq;
        for iy in wy0..=wy1 {
            for ix in wx0..=wx1 {
                let mut d = self.window_sq[(iy - ry0) * rw + ix - rx0];
                if edge {
                    // The nearest cell outside the grid is straight across the nearest edge.
                    let e = (ix + 1).min(iy + 1).min(w - ix).min(h - iy) as u32;
                    d = d.min(e * e);
                }
                let i = iy * w + ix;
                self.clear_sq[i] = d;
                let border = ix == 0 || iy == 0 || ix == w - 1 || iy == h - 1;
                self.flags[i] = (self.flags[i] & !BLOCKED) | if d < safe || border { BLOCKED } else { 0 };
            }
        }
        self.changed.clear();
        self.field.invalidate();
    }
}
