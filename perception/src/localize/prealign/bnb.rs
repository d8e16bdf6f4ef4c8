//! The coarse level of [`DistanceGrid::align`] by branch and bound (Hess et al. 2016 §V.C,
//! Algorithm 3, depth first, best child first) instead of scoring all 33 turns × 15 × 15 shifts
//! of the default window: that exhaustive lattice was a third of a perturbed depot scan's
//! instructions (callgrind, issue 18 speed).
//!
//! Same answer, not an approximation: a block is dropped only when its lower bound
//! ([`MinPyramid`]) is *above* the best score it could still beat — the turn's best so far, or
//! the [`FINE_CANDIDATES`]th best turn's — so every shift with the winning score is still
//! scored, and ties are broken as the lattice scan broke them (lowest score, then nearest the
//! guess, then the first in the scan's order: lower dy, then lower dx).

use shared_types::Pose2;

use super::{Coarse, DistanceGrid, COARSE_STEP_RAD, FINE_CANDIDATES};

/// A block of 2^level × 2^level lattice shifts starting at lattice index (a, b).
#[derive(Debug, Clone, Copy)]
struct Node {
    bound: u64,
    level: usize,
    a: i64,
    b: i64,
}

/// The exhaustive scan's preference among shifts: score, squared distance from the guess, dy, dx.
fn shift_key(score: u64, dx: i64, dy: i64) -> (u64, i64, i64, i64) {
    (score, dx * dx + dy * dy, dy, dx)
}

impl DistanceGrid {
    /// The [`FINE_CANDIDATES`] best coarse turns (their best lattice shift each), ranked as the
    /// exhaustive search ranks them ([`Coarse::rank`]).
    pub(super) fn coarse_bnb(&self, points: &[[f64; 2]], guess: Pose2, turns: i32, reach: i64, step: i64) -> Vec<Coarse> {
        let n = 2 * reach / step + 1;
        // The smallest level whose single block covers the lattice, within the pyramid; at least
        // 1, so that a node's children are one level down.
        let mut top = 1usize;
        while (1i64 << top) < n && top + 1 < self.pyramid.depth() {
            top += 1;
        }
        let size = 1i64 << top;
        let count = (2 * turns + 1) as usize;
        let mut cells: Vec<Vec<(i64, i64)>> = Vec::with_capacity(count);
        // The turns in order of their roots' best bound: a likely good turn first makes the
        // FINE_CANDIDATES-th score a tight threshold for the rest.
        let mut order: Vec<(u64, usize)> = Vec::with_capacity(count);
        let mut roots: Vec<Vec<Node>> = Vec::with_capacity(count);
        for (i, t) in (-turns..=turns).enumerate() {
            let mut placed = Vec::with_capacity(points.len());
            self.place(points, guess, f64::from(t) * COARSE_STEP_RAD, &mut placed);
            let mut r = Vec::new();
            for b in (0..n).step_by(size as usize) {
                for a in (0..n).step_by(size as usize) {
                    let bound = self.pyramid.bound(top, &placed, a * step - reach, b * step - reach);
                    r.push(Node { bound, level: top, a, b });
                }
            }
            order.push((r.iter().map(|x| x.bound).min().unwrap_or(u64::MAX), i));
            cells.push(placed);
            roots.push(r);
        }
        order.sort_unstable();
        let mut found: Vec<Coarse> = Vec::with_capacity(FINE_CANDIDATES + 1);
        let mut stack: Vec<Node> = Vec::new();
        for &(_, i) in &order {
            let t = -turns + i as i32;
            let threshold = if found.len() < FINE_CANDIDATES { u64::MAX } else { found[FINE_CANDIDATES - 1].score };
            if let Some(c) = self.best_shift_bnb(&cells[i], &roots[i], threshold, n, reach, step, &mut stack) {
                found.push(Coarse { t, ..c });
                found.sort_by_key(Coarse::rank);
                found.truncate(FINE_CANDIDATES);
            }
        }
        found
    }

    /// The best lattice shift of one turn whose score is at most `threshold`, if any.
    #[allow(clippy::too_many_arguments)]
    fn best_shift_bnb(&self, cells: &[(i64, i64)], roots: &[Node], threshold: u64, n: i64, reach: i64, step: i64, stack: &mut Vec<Node>) -> Option<Coarse> {
        let mut best: Option<(u64, i64, i64)> = None;
        let limit = |best: &Option<(u64, i64, i64)>| best.map_or(threshold, |b| b.0.min(threshold));
        stack.clear();
        let mut sorted: Vec<Node> = roots.to_vec();
        sorted.sort_unstable_by_key(|x| std::cmp::Reverse(x.bound));
        stack.extend(sorted);
        let mut children: Vec<Node> = Vec::with_capacity(4);
        while let Some(node) = stack.pop() {
            if node.bound > limit(&best) {
                continue;
            }
            let half = 1i64 << (node.level - 1);
            children.clear();
            for (da, db) in [(0, 0), (half, 0), (0, half), (half, half)] {
                let (a, b) = (node.a + da, node.b + db);
                if a >= n || b >= n {
                    continue;
                }
                let (dx, dy) = (a * step - reach, b * step - reach);
                if node.level == 1 {
                    // A single shift: its exact pooled score, as the lattice scan computes it.
                    let score = Self::cells_cost(&self.pooled, self.width, self.height, cells, dx, dy);
                    let key = shift_key(score, dx, dy);
                    if score <= threshold && best.is_none_or(|b| key < shift_key(b.0, b.1, b.2)) {
                        best = Some((score, dx, dy));
                    }
                } else {
                    let bound = self.pyramid.bound(node.level - 1, cells, dx, dy);
                    if bound <= limit(&best) {
                        children.push(Node { bound, level: node.level - 1, a, b });
                    }
                }
            }
            // Best child on top of the stack.
            children.sort_unstable_by_key(|x| std::cmp::Reverse(x.bound));
            stack.extend_from_slice(&children);
        }
        best.map(|(score, dx, dy)| Coarse { score, t: 0, dx, dy })
    }
}
