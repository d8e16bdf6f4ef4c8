//! The coarse and the fine level of [`DistanceGrid::align`] by branch and bound (Hess et al.
//! 2016 §V.C, Algorithm 3, depth first, best child first) instead of scoring all 33 turns ×
//! 15 × 15 shifts of the default window, then 3 × 9 turns × up to 13 × 13 single-cell shifts:
//! those exhaustive lattices were a third of a perturbed depot scan's instructions (callgrind,
//! issue 18 speed).
//!
//! Same answer, not an approximation: a block is dropped only when its lower bound
//! ([`MinPyramid`]) is *above* the best score it could still beat — the turn's best so far, or
//! the [`FINE_CANDIDATES`]th best turn's, or (fine level) one below the best of the turns
//! scored before — so every shift with the winning score is still scored, and ties are broken
//! as the lattice scan broke them (lowest score, then nearest the guess, then the first in the
//! scan's order: lower dy, then lower dx).

use shared_types::Pose2;

use super::{Coarse, DistanceGrid, MinPyramid, COARSE_STEP_RAD, FINE_CANDIDATES};

/// A block of 2^level × 2^level lattice shifts starting at lattice index (a, b).
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    bound: u64,
    level: usize,
    a: i64,
    b: i64,
}

/// The exhaustive scan's preference among shifts: score, squared distance from the guess, dy, dx.
fn shift_key(score: u64, dx: i64, dy: i64) -> (u64, i64, i64, i64) {
    (score, dx * dx + dy * dy, dy, dx)
}

/// `n × n` shifts `origin + step·(a, b)` (cells), 0 ≤ a, b < n, scored on `field` and bounded
/// by `pyramid` (built for that field and step).
struct Lattice<'a> {
    field: &'a [u16],
    width: usize,
    height: usize,
    pyramid: &'a MinPyramid,
    n: i64,
    origin: (i64, i64),
    step: i64,
}

impl Lattice<'_> {
    fn shift(&self, a: i64, b: i64) -> (i64, i64) {
        (self.origin.0 + a * self.step, self.origin.1 + b * self.step)
    }

    /// The blocks of the smallest level whose single block covers the lattice, within the
    /// pyramid; at least 1, so that a node's children are one level down.
    fn roots(&self, cells: &[(i64, i64)]) -> Vec<Node> {
        let mut top = 1usize;
        while (1i64 << top) < self.n && top + 1 < self.pyramid.depth() {
            top += 1;
        }
        let size = 1usize << top;
        let mut roots = Vec::new();
        for b in (0..self.n).step_by(size) {
            for a in (0..self.n).step_by(size) {
                let (dx, dy) = self.shift(a, b);
                roots.push(Node { bound: self.pyramid.bound(top, cells, dx, dy), level: top, a, b });
            }
        }
        roots
    }
}

impl DistanceGrid {
    /// The [`FINE_CANDIDATES`] best coarse turns (their best lattice shift each), ranked as the
    /// exhaustive search ranks them ([`Coarse::rank`]).
    pub(super) fn coarse_bnb(&self, points: &[[f64; 2]], guess: Pose2, turns: i32, reach: i64, step: i64) -> Vec<Coarse> {
        let lattice = Lattice { field: &self.pooled, width: self.width, height: self.height, pyramid: &self.pyramid, n: 2 * reach / step + 1, origin: (-reach, -reach), step };
        let count = (2 * turns + 1) as usize;
        let mut cells: Vec<Vec<(i64, i64)>> = Vec::with_capacity(count);
        // The turns in order of their roots' best bound: a likely good turn first makes the
        // FINE_CANDIDATES-th score a tight threshold for the rest.
        let mut order: Vec<(u64, usize)> = Vec::with_capacity(count);
        let mut roots: Vec<Vec<Node>> = Vec::with_capacity(count);
        for (i, t) in (-turns..=turns).enumerate() {
            let mut placed = Vec::with_capacity(points.len());
            self.place(points, guess, f64::from(t) * COARSE_STEP_RAD, &mut placed);
            let r = lattice.roots(&placed);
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
            if let Some((score, dx, dy)) = Self::best_shift_bnb(&lattice, &cells[i], &roots[i], threshold, &mut stack) {
                found.push(Coarse { score, t, dx, dy });
                found.sort_by_key(Coarse::rank);
                found.truncate(FINE_CANDIDATES);
            }
        }
        found
    }

    /// The fine level's best single-cell shift within ± `reach` of `centre` whose score is at
    /// most `threshold`, if any: what [`DistanceGrid::best_shift`] finds on `cost` when its
    /// score is that low.
    pub(super) fn fine_bnb(&self, cells: &[(i64, i64)], threshold: u64, reach: i64, centre: (i64, i64), stack: &mut Vec<Node>) -> Option<(u64, i64, i64)> {
        let lattice = Lattice { field: &self.cost, width: self.width, height: self.height, pyramid: &self.fine_pyramid, n: 2 * reach + 1, origin: (centre.0 - reach, centre.1 - reach), step: 1 };
        let roots = lattice.roots(cells);
        Self::best_shift_bnb(&lattice, cells, &roots, threshold, stack)
    }

    /// The best shift (score, dx, dy) of one turn's `cells` on `lattice` whose score is at most
    /// `threshold`, if any.
    fn best_shift_bnb(lattice: &Lattice, cells: &[(i64, i64)], roots: &[Node], threshold: u64, stack: &mut Vec<Node>) -> Option<(u64, i64, i64)> {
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
                if a >= lattice.n || b >= lattice.n {
                    continue;
                }
                let (dx, dy) = lattice.shift(a, b);
                if node.level == 1 {
                    // A single shift: its exact score, as the lattice scan computes it.
                    let score = Self::cells_cost(lattice.field, lattice.width, lattice.height, cells, dx, dy);
                    let key = shift_key(score, dx, dy);
                    if score <= threshold && best.is_none_or(|b| key < shift_key(b.0, b.1, b.2)) {
                        best = Some((score, dx, dy));
                    }
                } else {
                    let bound = lattice.pyramid.bound(node.level - 1, cells, dx, dy);
                    if bound <= limit(&best) {
                        children.push(Node { bound, level: node.level - 1, a, b });
                    }
                }
            }
            // Best child on top of the stack.
            children.sort_unstable_by_key(|x| std::cmp::Reverse(x.bound));
            stack.extend_from_slice(&children);
        }
        best
    }
}
