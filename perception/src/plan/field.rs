//! The distance field from the goal (thesis §7's "potential field", Corke's DXform): the exact
//! 8-connected path length to the goal for every free cell, and the steepest-descent cell path.
//!
//! Edge costs are only 1 and √2, so Dijkstra needs no heap: with one FIFO queue per edge cost,
//! each queue receives keys in non-decreasing order (keys are the popped minimum plus a fixed
//! cost), and the smaller of the two fronts is the global minimum — Dijkstra with K distinct arc
//! lengths (Dinic 1978; Ahuja, Mehlhorn, Orlin & Tarjan 1990, "Faster algorithms for the shortest
//! path problem", §2). O(cells), exact octile distances.
//!
//! The expansion stops once a requested start is settled and resumes for a later start, so one
//! field serves every start until the map or goal changes (thesis §7: computed once, reused).

use std::collections::VecDeque;

/// Cell flag: the robot's centre may not be here (obstacle, inflated band, or grid border).
pub const BLOCKED: u8 = 1;

const SQRT2: f32 = std::f32::consts::SQRT_2;

/// The field and the state of its expansion.
#[derive(Debug, Default)]
pub struct DistanceField {
    width: usize,
    /// Path length to the goal in cells; ∞ where not (yet) reached, −∞ on blocked cells.
    pub values: Vec<f32>,
    straight: VecDeque<(u32, f32)>,
    diagonal: VecDeque<(u32, f32)>,
    goal: Option<usize>,
    settled: usize,
}

impl DistanceField {
    /// Starts a new field from `goal` (an unblocked cell index). Blocked cells get the value
    /// −∞, so a relaxation (`cost < value`) never enters them and the inner loop reads one
    /// array instead of two.
    pub fn reset(&mut self, width: usize, flags: &[u8], goal: usize) {
        self.width = width;
        self.values.resize(flags.len(), 0.0);
        for (v, f) in self.values.iter_mut().zip(flags) {
            *v = if f & BLOCKED != 0 { f32::NEG_INFINITY } else { f32::INFINITY };
        }
        self.straight.clear();
        self.diagonal.clear();
        self.values[goal] = 0.0;
        self.straight.push_back((goal as u32, 0.0));
        self.goal = Some(goal);
        self.settled = 0;
    }

    /// Forgets the goal (the map changed): the next plan restarts the field.
    pub fn invalidate(&mut self) {
        self.goal = None;
    }

    /// The goal cell the field was started from.
    pub fn goal(&self) -> Option<usize> {
        self.goal
    }

    /// Cells settled so far.
    pub fn settled_count(&self) -> usize {
        self.settled
    }

    /// True when `cell`'s value is final: below every key still queued (Dijkstra's invariant),
    /// or equal to the smallest (then nothing can lower it either).
    pub fn is_final(&self, cell: usize) -> bool {
        let v = self.values[cell];
        let front = |q: &VecDeque<(u32, f32)>| q.front().map_or(f32::INFINITY, |e| e.1);
        v.is_finite() && v <= front(&self.straight).min(front(&self.diagonal))
    }

    /// Expands until `target`'s value is final (`Some`) or the reachable region is exhausted
    /// (`None` target or unreachable). Returns whether `target` is final. The grid border must
    /// be BLOCKED (so neighbours never leave the grid).
    ///
    /// Queue entries carry their key, so the loop compares keys without touching the grid, and
    /// an entry is stale exactly when its key is above the cell's value (values only decrease,
    /// strictly, so a cell has one live entry).
    pub fn expand_until(&mut self, target: Option<usize>) -> bool {
        if let Some(t) = target {
            if self.is_final(t) {
                return true;
            }
        }
        let w = self.width;
        loop {
            let a = self.straight.front().map(|e| e.1);
            let b = self.diagonal.front().map(|e| e.1);
            let entry = match (a, b) {
                (Some(a), Some(b)) if b < a => self.diagonal.pop_front(),
                (Some(_), _) => self.straight.pop_front(),
                (None, Some(_)) => self.diagonal.pop_front(),
                (None, None) => return false,
            };
            let Some((cell, d)) = entry else { return false };
            let c = cell as usize;
            let v = &mut self.values;
            if d > v[c] {
                continue;
            }
            self.settled += 1;
            // Border cells are BLOCKED (value −∞) and never queued, so c ± 1 and c ± w stay on
            // the grid.
            let (e, west, n, s) = (c + 1, c - 1, c + w, c - w);
            let straight_cost = d + 1.0;
            for nb in [e, west, n, s] {
                if straight_cost < v[nb] {
                    v[nb] = straight_cost;
                    self.straight.push_back((nb as u32, straight_cost));
                }
            }
            // A diagonal step may not cut a blocked corner: both orthogonal cells must be free.
            let diagonal_cost = d + SQRT2;
            let open = |i: usize, v: &[f32]| v[i] != f32::NEG_INFINITY;
            for (nb, o1, o2) in [(n + 1, n, e), (n - 1, n, west), (s + 1, s, e), (s - 1, s, west)] {
                if diagonal_cost < v[nb] && open(o1, v) && open(o2, v) {
                    v[nb] = diagonal_cost;
                    self.diagonal.push_back((nb as u32, diagonal_cost));
                }
            }
            if Some(c) == target {
                return true;
            }
        }
    }

    /// Steepest descent from the settled cell `start` to the goal, pushing cell indices
    /// (start first, goal last) into `path`. Each step goes to the neighbour minimising
    /// value + step cost, which on an exact field is an optimal predecessor, so the cell path's
    /// length equals the field value at the start. Returns false when `start` is unreached.
    pub fn descend(&self, flags: &[u8], start: usize, path: &mut Vec<usize>) -> bool {
        path.clear();
        if !self.values.get(start).is_some_and(|v| v.is_finite()) || flags[start] & BLOCKED != 0 {
            return false;
        }
        let w = self.width;
        let free = |i: usize| flags[i] & BLOCKED == 0;
        let mut c = start;
        path.push(c);
        // The value strictly decreases each step, so this ends within `values.len()` steps.
        for _ in 0..self.values.len() {
            if self.values[c] == 0.0 {
                return true;
            }
            let (e, west, n, s) = (c + 1, c - 1, c + w, c - w);
            let mut best = (f32::INFINITY, c);
            for nb in [e, west, n, s] {
                if free(nb) && self.values[nb] + 1.0 < best.0 {
                    best = (self.values[nb] + 1.0, nb);
                }
            }
            for (nb, o1, o2) in [(n + 1, n, e), (n - 1, n, west), (s + 1, s, e), (s - 1, s, west)] {
                if free(nb) && free(o1) && free(o2) && self.values[nb] + SQRT2 < best.0 {
                    best = (self.values[nb] + SQRT2, nb);
                }
            }
            if best.1 == c || self.values[best.1] >= self.values[c] {
                return false;
            }
            c = best.1;
            path.push(c);
        }
        false
    }
}
