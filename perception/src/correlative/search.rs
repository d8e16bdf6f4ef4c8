//! Branch and bound over x, y and heading (Hess et al. 2016, §V.C, Algorithm 3; Cartographer's
//! `FastCorrelativeScanMatcher2D::BranchAndBound`). The scan is rotated once per heading of the
//! window and discretised to cells relative to the window centre; a candidate is then a heading
//! and an integer cell offset, and its score is one table lookup per point. Candidates start as
//! blocks of 2^(depth−1) × 2^(depth−1) offsets scored at the coarsest level; the best-scoring
//! block is split first (depth first), and a block whose bound cannot beat the best leaf found so
//! far is dropped. Leaves are exact, so the result is the lattice maximum.

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use super::grid::MAX_VALUE;
use super::pyramid::CellBox;
use super::{CorrelativeError, MatchGrid, Pyramid};

/// Where to search: poses within `half_x_m` / `half_y_m` (along the grid axes) and
/// `half_angle_rad` of `centre`; `half_angle_rad ≥ π` searches every heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchWindow {
    /// Centre of the window, `map_from_base`.
    pub centre: Pose2,
    /// Half extent along the grid's x axis (m).
    pub half_x_m: f64,
    /// Half extent along the grid's y axis (m).
    pub half_y_m: f64,
    /// Half extent of the heading (rad).
    pub half_angle_rad: f64,
}

impl SearchWindow {
    /// A square window of ±`linear_m` and ±`angular_rad` around `centre`.
    pub fn around(centre: Pose2, linear_m: f64, angular_rad: f64) -> SearchWindow {
        SearchWindow { centre, half_x_m: linear_m, half_y_m: linear_m, half_angle_rad: angular_rad }
    }

    /// Every cell of the grid and every heading.
    pub fn whole_map(grid: &MatchGrid) -> SearchWindow {
        let (cx, cy) = (grid.width() as i64 / 2, grid.height() as i64 / 2);
        let (x, y) = grid.cell_center(cx, cy);
        let res = grid.resolution();
        SearchWindow {
            centre: Pose2::new(x, y, grid.origin().theta),
            half_x_m: (cx + 1) as f64 * res,
            half_y_m: (cy + 1) as f64 * res,
            half_angle_rad: std::f64::consts::PI,
        }
    }
}

/// A neighbourhood the search must not return: poses within `radius_m` and `angle_rad` of
/// `centre` (the best match and its near duplicates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exclusion {
    /// The pose whose neighbours are excluded.
    pub centre: Pose2,
    /// Distance (m) below which a pose is a neighbour…
    pub radius_m: f64,
    /// … when its heading is also within this (rad).
    pub angle_rad: f64,
}

impl Exclusion {
    /// True when `pose` is a neighbour of the centre.
    pub fn contains(&self, pose: &Pose2) -> bool {
        wrap_angle(pose.theta - self.centre.theta).abs() <= self.angle_rad && pose.distance_to(&self.centre) <= self.radius_m
    }
}

/// A pose of the lattice and its score: the mean likelihood of the scan's points, 0…1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// `map_from_base`.
    pub pose: Pose2,
    /// Mean likelihood of the points at `pose`.
    pub score: f64,
}

/// What a search did (for benchmarks and diagnostics).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SearchStats {
    /// Headings searched.
    pub headings: usize,
    /// Heading step (rad).
    pub angle_step_rad: f64,
    /// Candidates (blocks and leaves) scored.
    pub scored: u64,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    heading: u32,
    ox: i32,
    oy: i32,
    score: u32,
}

/// The scan discretised for one window: per heading, the points' cells relative to the
/// window centre's offset (0, 0).
struct Discretised {
    headings: Vec<f64>,
    cells: Vec<[i32; 2]>,
    /// `cells` as linear offsets into the pyramid's levels ([`Pyramid::offsets`]).
    offsets: Vec<i64>,
    /// The box of each heading's cells.
    bounds: Vec<CellBox>,
    points: usize,
    centre_cell: (i64, i64),
    min: (i64, i64),
    max: (i64, i64),
}

impl Discretised {
    fn heading_cells(&self, heading: u32) -> &[[i32; 2]] {
        let start = heading as usize * self.points;
        &self.cells[start..start + self.points]
    }

    fn heading_offsets(&self, heading: u32) -> &[i64] {
        let start = heading as usize * self.points;
        &self.offsets[start..start + self.points]
    }
}

/// The matcher over one grid; build once per map (or submap), search many times.
#[derive(Debug, Clone)]
pub struct CorrelativeMatcher {
    grid: MatchGrid,
    pyramid: Pyramid,
}

impl CorrelativeMatcher {
    /// Precomputes `depth` levels (Cartographer uses 7 at 5 cm: blocks up to 3.2 m).
    pub fn new(grid: MatchGrid, depth: usize) -> CorrelativeMatcher {
        let pyramid = Pyramid::new(&grid, depth);
        CorrelativeMatcher { grid, pyramid }
    }

    /// The grid searched.
    pub fn grid(&self) -> &MatchGrid {
        &self.grid
    }

    /// Its max-grids.
    pub fn pyramid(&self) -> &Pyramid {
        &self.pyramid
    }

    /// Score (0…1) of `points_in_base` placed at `pose`: mean likelihood of the cells they fall in.
    pub fn score(&self, points_in_base: &[[f64; 2]], pose: Pose2) -> f64 {
        if points_in_base.is_empty() {
            return 0.0;
        }
        let total: u32 = points_in_base
            .iter()
            .map(|p| {
                let (x, y) = pose.transform_point(p[0], p[1]);
                let (ix, iy) = self.grid.cell_of(x, y);
                u32::from(self.grid.value(ix, iy))
            })
            .sum();
        normalise(total, points_in_base.len())
    }

    /// The best pose of the window's lattice with a score ≥ `min_score` where the robot may stand,
    /// or `None`.
    pub fn best(&self, points_in_base: &[[f64; 2]], window: &SearchWindow, min_score: f64) -> Result<(Option<Match>, SearchStats), CorrelativeError> {
        self.search(points_in_base, window, min_score, None)
    }

    /// As [`CorrelativeMatcher::best`], but no pose inside `exclusion`: the best distinct alternative.
    pub fn best_excluding(&self, points_in_base: &[[f64; 2]], window: &SearchWindow, min_score: f64, exclusion: &Exclusion) -> Result<(Option<Match>, SearchStats), CorrelativeError> {
        self.search(points_in_base, window, min_score, Some(exclusion))
    }

    /// Every lattice pose scored at the finest level, the slow reference the branch and bound must
    /// equal (tests only need it; it is public so benchmarks can compare too).
    pub fn brute_force(&self, points_in_base: &[[f64; 2]], window: &SearchWindow) -> Result<Option<Match>, CorrelativeError> {
        let d = self.discretise(points_in_base, window)?;
        let mut best: Option<Candidate> = None;
        for heading in 0..d.headings.len() as u32 {
            for ox in d.min.0..=d.max.0 {
                for oy in d.min.1..=d.max.1 {
                    if !self.grid.is_free(d.centre_cell.0 + ox, d.centre_cell.1 + oy) {
                        continue;
                    }
                    let score = self.block_score(&d, 0, heading, ox, oy);
                    if best.is_none_or(|b| score > b.score) {
                        best = Some(Candidate { heading, ox: ox as i32, oy: oy as i32, score });
                    }
                }
            }
        }
        Ok(best.map(|c| self.to_match(&d, &c, window)))
    }

    fn search(&self, points_in_base: &[[f64; 2]], window: &SearchWindow, min_score: f64, exclusion: Option<&Exclusion>) -> Result<(Option<Match>, SearchStats), CorrelativeError> {
        if !min_score.is_finite() {
            return Err(CorrelativeError::NonFinite { what: "minimum score" });
        }
        let d = self.discretise(points_in_base, window)?;
        let top = self.pyramid.depth() - 1;
        let mut stats = SearchStats { headings: d.headings.len(), angle_step_rad: angle_step(&d.headings), scored: 0 };
        let mut candidates = self.top_candidates(&d, top);
        stats.scored += candidates.len() as u64;
        let threshold = (min_score.max(0.0) * f64::from(MAX_VALUE) * d.points as f64).ceil() as u32;
        let mut state = Bound { threshold, best: None, exclusion, top: None, stats: &mut stats };
        self.descend(&d, window, top, &mut candidates, &mut state);
        let best = state.best.map(|c| self.to_match(&d, &c, window));
        Ok((best, stats))
    }

    /// Up to `distinct.count` pairwise distinct poses (no two within `distinct.radius_m` and
    /// `distinct.angle_rad`), best first, each scoring ≥ `min_score` and ≥ `distinct.within` ×
    /// the best: one branch and bound whose bound is the worst kept candidate once the list is
    /// full. What a caller verifies when the score alone cannot tell places apart.
    pub fn distinct_best(&self, points_in_base: &[[f64; 2]], window: &SearchWindow, min_score: f64, distinct: &Distinct) -> Result<(Vec<Match>, SearchStats), CorrelativeError> {
        if !min_score.is_finite() || !distinct.within.is_finite() {
            return Err(CorrelativeError::NonFinite { what: "minimum score" });
        }
        let d = self.discretise(points_in_base, window)?;
        let top_level = self.pyramid.depth() - 1;
        let mut stats = SearchStats { headings: d.headings.len(), angle_step_rad: angle_step(&d.headings), scored: 0 };
        let mut candidates = self.top_candidates(&d, top_level);
        stats.scored += candidates.len() as u64;
        let floor = (min_score.max(0.0) * f64::from(MAX_VALUE) * d.points as f64).ceil() as u32;
        let top = TopK { distinct: *distinct, floor, entries: Vec::with_capacity(distinct.count + 1) };
        let mut state = Bound { threshold: floor, best: None, exclusion: None, top: Some(top), stats: &mut stats };
        self.descend(&d, window, top_level, &mut candidates, &mut state);
        let entries = state.top.map(|t| t.entries).unwrap_or_default();
        Ok((entries.iter().map(|(c, _)| self.to_match(&d, c, window)).collect(), stats))
    }

    fn top_candidates(&self, d: &Discretised, top: usize) -> Vec<Candidate> {
        let step = 1i64 << top;
        let mut candidates = Vec::new();
        for heading in 0..d.headings.len() as u32 {
            let mut ox = d.min.0;
            while ox <= d.max.0 {
                let mut oy = d.min.1;
                while oy <= d.max.1 {
                    if self.pyramid.any_free(top, d.centre_cell.0 + ox, d.centre_cell.1 + oy) {
                        let score = self.block_score(d, top, heading, ox, oy);
                        candidates.push(Candidate { heading, ox: ox as i32, oy: oy as i32, score });
                    }
                    oy += step;
                }
                ox += step;
            }
        }
        candidates
    }

    fn descend(&self, d: &Discretised, window: &SearchWindow, level: usize, candidates: &mut [Candidate], state: &mut Bound) {
        candidates.sort_unstable_by_key(|c| std::cmp::Reverse(c.score));
        for &c in candidates.iter() {
            if c.score < state.threshold {
                break;
            }
            if level == 0 {
                let pose = self.pose_of(d, &c, window);
                if state.exclusion.is_some_and(|e| e.contains(&pose)) {
                    continue;
                }
                match &mut state.top {
                    Some(top) => state.threshold = top.offer(c, pose),
                    None => {
                        state.threshold = c.score + 1;
                        state.best = Some(c);
                    }
                }
                continue;
            }
            let (child_level, half) = (level - 1, 1i64 << (level - 1));
            // The four children in one pass over the points (`Pyramid::sum_quad`); on the stack,
            // since a whole-map search splits some 10^5 blocks.
            let sums = self.pyramid.sum_quad(child_level, d.heading_cells(c.heading), d.heading_offsets(c.heading), &d.bounds[c.heading as usize], (i64::from(c.ox), i64::from(c.oy)), half);
            let mut children = [c; 4];
            let mut kept = 0;
            for (&(dx, dy), score) in [(0, 0), (half, 0), (0, half), (half, half)].iter().zip(sums) {
                let (ox, oy) = (i64::from(c.ox) + dx, i64::from(c.oy) + dy);
                if ox > d.max.0 || oy > d.max.1 || !self.pyramid.any_free(child_level, d.centre_cell.0 + ox, d.centre_cell.1 + oy) {
                    continue;
                }
                let child = Candidate { heading: c.heading, ox: ox as i32, oy: oy as i32, score };
                if state.exclusion.is_some_and(|e| self.block_excluded(d, &child, child_level, window, e)) {
                    continue;
                }
                state.stats.scored += 1;
                if score >= state.threshold {
                    children[kept] = child;
                    kept += 1;
                }
            }
            self.descend(d, window, child_level, &mut children[..kept], state);
        }
    }

    /// True when every offset of the block lies inside the exclusion (its corners do, and a disc
    /// is convex).
    fn block_excluded(&self, d: &Discretised, c: &Candidate, level: usize, window: &SearchWindow, exclusion: &Exclusion) -> bool {
        let w = (1i32 << level) - 1;
        [(0, 0), (w, 0), (0, w), (w, w)].iter().all(|&(dx, dy)| {
            let corner = Candidate { ox: c.ox + dx, oy: c.oy + dy, ..*c };
            exclusion.contains(&self.pose_of(d, &corner, window))
        })
    }

    /// The pyramid's bound at `level` for `heading`'s cells shifted by (ox, oy).
    #[inline]
    fn block_score(&self, d: &Discretised, level: usize, heading: u32, ox: i64, oy: i64) -> u32 {
        self.pyramid.sum_offsets(level, d.heading_cells(heading), d.heading_offsets(heading), &d.bounds[heading as usize], ox, oy)
    }

    fn pose_of(&self, d: &Discretised, c: &Candidate, window: &SearchWindow) -> Pose2 {
        let res = self.grid.resolution();
        let (s, co) = self.grid.origin().theta.sin_cos();
        let (gx, gy) = (f64::from(c.ox) * res, f64::from(c.oy) * res);
        Pose2::new(window.centre.x + co * gx - s * gy, window.centre.y + s * gx + co * gy, wrap_angle(d.headings[c.heading as usize]))
    }

    fn to_match(&self, d: &Discretised, c: &Candidate, window: &SearchWindow) -> Match {
        Match { pose: self.pose_of(d, c, window), score: normalise(c.score, d.points) }
    }

    fn discretise(&self, points_in_base: &[[f64; 2]], window: &SearchWindow) -> Result<Discretised, CorrelativeError> {
        if points_in_base.is_empty() {
            return Err(CorrelativeError::BadParameter { name: "points", reason: "a scan needs at least one point".into() });
        }
        if points_in_base.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(CorrelativeError::NonFinite { what: "scan point" });
        }
        let w = window;
        if !w.centre.is_finite() || ![w.half_x_m, w.half_y_m, w.half_angle_rad].iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(CorrelativeError::BadParameter { name: "window", reason: format!("{w:?} needs a finite centre and finite, non-negative extents") });
        }
        let res = self.grid.resolution();
        // Hess et al. 2016 Eq. 7: the heading step that moves the farthest point by one cell.
        let max_range = points_in_base.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max).max(res);
        let step = (1.0 - res * res / (2.0 * max_range * max_range)).clamp(-1.0, 1.0).acos();
        let headings: Vec<f64> = if w.half_angle_rad >= std::f64::consts::PI {
            let count = (std::f64::consts::TAU / step).ceil() as usize;
            (0..count).map(|i| w.centre.theta + i as f64 * std::f64::consts::TAU / count as f64).collect()
        } else {
            let n = (w.half_angle_rad / step).ceil() as i64;
            (-n..=n).map(|i| w.centre.theta + i as f64 * step).collect()
        };
        let to_grid = self.grid.origin().inverse();
        let mut cells = Vec::with_capacity(headings.len() * points_in_base.len());
        for &heading in &headings {
            let placed = Pose2::new(w.centre.x, w.centre.y, heading);
            for p in points_in_base {
                let (x, y) = placed.transform_point(p[0], p[1]);
                let (gx, gy) = to_grid.transform_point(x, y);
                cells.push([(gx / res).floor() as i32, (gy / res).floor() as i32]);
            }
        }
        let (nx, ny) = ((w.half_x_m / res).ceil() as i64, (w.half_y_m / res).ceil() as i64);
        let mut offsets = Vec::with_capacity(cells.len());
        self.pyramid.offsets(&cells, &mut offsets);
        let bounds = cells.chunks(points_in_base.len()).map(CellBox::of).collect();
        Ok(Discretised {
            headings,
            cells,
            offsets,
            bounds,
            points: points_in_base.len(),
            centre_cell: self.grid.cell_of(w.centre.x, w.centre.y),
            min: (-nx, -ny),
            max: (nx, ny),
        })
    }
}

/// How [`CorrelativeMatcher::distinct_best`] keeps its candidates apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distinct {
    /// At most this many candidates.
    pub count: usize,
    /// Each scores at least this fraction of the best (0…1).
    pub within: f64,
    /// Two poses closer than this (m) …
    pub radius_m: f64,
    /// … and turned less than this (rad) are one candidate (the better is kept).
    pub angle_rad: f64,
}

/// The distinct candidates so far, best first.
struct TopK {
    distinct: Distinct,
    floor: u32,
    entries: Vec<(Candidate, Pose2)>,
}

impl TopK {
    /// Keeps `c` unless a better neighbour is kept; drops the worse neighbours it replaces.
    /// Returns the score a leaf now needs.
    fn offer(&mut self, c: Candidate, pose: Pose2) -> u32 {
        let dist = self.distinct;
        let near = |p: &Pose2| p.distance_to(&pose) <= dist.radius_m && wrap_angle(p.theta - pose.theta).abs() <= dist.angle_rad;
        if !self.entries.iter().any(|(e, p)| e.score >= c.score && near(p)) {
            self.entries.retain(|(_, p)| !near(p));
            let at = self.entries.partition_point(|(e, _)| e.score >= c.score);
            self.entries.insert(at, (c, pose));
            self.entries.truncate(dist.count.max(1));
        }
        let best = self.entries.first().map_or(0, |(e, _)| e.score);
        let relative = (dist.within.clamp(0.0, 1.0) * f64::from(best)).ceil() as u32;
        let mut threshold = self.floor.max(relative);
        if self.entries.len() >= dist.count.max(1) {
            threshold = threshold.max(self.entries.last().map_or(0, |(e, _)| e.score + 1));
        }
        threshold
    }
}

struct Bound<'a> {
    threshold: u32,
    best: Option<Candidate>,
    exclusion: Option<&'a Exclusion>,
    top: Option<TopK>,
    stats: &'a mut SearchStats,
}

fn normalise(total: u32, points: usize) -> f64 {
    f64::from(total) / (f64::from(MAX_VALUE) * points.max(1) as f64)
}

fn angle_step(headings: &[f64]) -> f64 {
    if headings.len() < 2 {
        0.0
    } else {
        headings[1] - headings[0]
    }
}
