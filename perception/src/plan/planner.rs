//! The planner: inflation, goal and start handling, distance field and descent (thesis §7).
//! Inflation is in `inflate.rs`; smoothing, the time law and the payload in `finish.rs`, which
//! builds on this file (never the other way round). Buffers live in the struct and are reused:
//! a replan allocates only while a buffer grows past its largest size so far (a bigger overlay,
//! a longer path), never in the steady state.

use shared_types::map::{OccupancyGrid, UNKNOWN};
use shared_types::Pose2;

use super::edt::EdtScratch;
use super::field::{DistanceField, BLOCKED};
use super::settings::{squared_cells, PlanSettings};
use super::smooth::{floor, GridPoint};
use super::timing::TimingScratch;
use super::PlanError;

/// Cell flag: an obstacle of the static map (occupied, or unknown when configured so).
pub(crate) const STATIC_OBSTACLE: u8 = 4;
/// Cell flag: an obstacle from the overlay.
pub(crate) const OVERLAY_OBSTACLE: u8 = 8;

/// Scale-mode cells at or above this probability are obstacles.
const OCCUPIED_FROM: i8 = 50;

/// The grid's placement in `map`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridFrame {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell edge (m).
    pub resolution: f64,
    /// Pose of cell (0, 0)'s lower-left corner in `map`.
    pub origin: Pose2,
}

impl GridFrame {
    /// A `map` point in grid units, or `None` off the grid or not finite.
    pub fn to_grid(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let (lx, ly) = self.origin.inverse().transform_point(x, y);
        let (gx, gy) = (lx / self.resolution, ly / self.resolution);
        (gx >= 0.0 && gy >= 0.0 && gx < self.width as f64 && gy < self.height as f64).then_some((gx, gy))
    }

    /// A grid point in `map`.
    pub fn to_map(&self, g: (f64, f64)) -> (f64, f64) {
        self.origin.transform_point(g.0 * self.resolution, g.1 * self.resolution)
    }

    /// The cell index of a grid point.
    pub fn index(&self, g: (f64, f64)) -> usize {
        (floor(g.1).max(0) as usize).min(self.height - 1) * self.width + (floor(g.0).max(0) as usize).min(self.width - 1)
    }

    /// Centre of cell `i` in grid units.
    pub fn centre(&self, i: usize) -> (f64, f64) {
        ((i % self.width) as f64 + 0.5, (i / self.width) as f64 + 0.5)
    }
}

/// What a successful plan did besides filling the payload.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanInfo {
    /// How far the start was moved out of the inflated band (m); 0 when it was free.
    pub start_moved_m: f64,
    /// How far the goal was moved out of the inflated band (m); 0 when it was free.
    pub goal_moved_m: f64,
    /// Cells of the steepest-descent path.
    pub cell_path_cells: usize,
    /// Its length, the exact 8-connected optimum (m).
    pub cell_path_length_m: f64,
    /// Length of the smoothed, resampled path (m).
    pub length_m: f64,
    /// Points written.
    pub points: usize,
    /// Time of the last point (s).
    pub duration_s: f64,
    /// 1 when the time law met every limit with its local caps; > 1 when it had to slow the
    /// whole path by this factor.
    pub time_scale: f64,
}

/// Buffers of the last three stages (`finish.rs`), reused between plans. Declared here, with
/// the planner that owns them, so that `finish.rs` depends on this file and not the reverse.
#[derive(Debug, Default)]
pub(crate) struct FinishBuffers {
    pub(crate) raw: Vec<GridPoint>,
    pub(crate) pulled: Vec<GridPoint>,
    pub(crate) coarse: Vec<GridPoint>,
    pub(crate) scratch: Vec<GridPoint>,
    pub(crate) fine: Vec<GridPoint>,
    pub(crate) metres: Vec<(f64, f64)>,
    pub(crate) clearance: Vec<f64>,
    pub(crate) times: Vec<f64>,
    pub(crate) timing: TimingScratch,
}

/// The planner for one static map, with an obstacle overlay.
#[derive(Debug)]
pub struct Planner {
    pub(crate) frame: GridFrame,
    pub(crate) settings: PlanSettings,
    /// BLOCKED | STATIC_OBSTACLE | OVERLAY_OBSTACLE per cell.
    pub(crate) flags: Vec<u8>,
    /// Squared distance to the nearest obstacle (cells²), exact.
    pub(crate) clear_sq: Vec<u32>,
    pub(crate) safe_sq: u32,
    pub(crate) preferred_sq: u32,
    /// Distances beyond this many cells are not needed exactly (see `squared_edt`).
    pub(crate) edt_cap: u32,
    pub(crate) field: DistanceField,
    pub(crate) edt: EdtScratch,
    /// The overlay's cells, sorted and unique.
    overlay: Vec<usize>,
    /// The next overlay while [`Planner::set_overlay`] compares it with `overlay` (swapped in,
    /// so neither is reallocated).
    overlay_next: Vec<usize>,
    /// The inflation must be rebuilt from scratch (new planner, or `invalidate`).
    pub(crate) needs_full: bool,
    /// Cells whose obstacle state changed since the inflation was last brought up to date.
    pub(crate) changed: Vec<usize>,
    /// Scratch of the windowed EDT.
    pub(crate) window_sq: Vec<u32>,
    pub(crate) window_obstacle: Vec<bool>,
    candidates: Vec<(u64, usize)>,
    /// The last descended cell path (start first).
    pub(crate) cells: Vec<usize>,
    pub(crate) finish: FinishBuffers,
    pub(crate) info: PlanInfo,
}

impl Planner {
    /// A planner for `grid`. Allocates every buffer for the grid's size.
    pub fn new(grid: &OccupancyGrid, settings: PlanSettings) -> Result<Planner, PlanError> {
        let (w, h) = (grid.width, grid.height);
        if w < 3 || h < 3 || grid.cells.len() != w * h || !(grid.resolution.is_finite() && grid.resolution > 0.0) || !grid.origin.is_finite() {
            return Err(PlanError::BadMap(format!(
                "{w} × {h} cells ({} values) at resolution {}: need ≥ 3 × 3 cells, one value each, a positive resolution and a finite origin",
                grid.cells.len(),
                grid.resolution
            )));
        }
        if w * h >= u32::MAX as usize {
            return Err(PlanError::BadMap(format!("{w} × {h} cells: too many for 32-bit cell indices")));
        }
        let unknown_blocks = settings.unknown_is_obstacle();
        let flags = grid
            .cells
            .iter()
            .map(|&c| {
                let obstacle = c >= OCCUPIED_FROM || (c == UNKNOWN || c < 0) && unknown_blocks;
                if obstacle { STATIC_OBSTACLE } else { 0 }
            })
            .collect();
        let res = grid.resolution;
        let c = &settings.config;
        Ok(Planner {
            frame: GridFrame { width: w, height: h, resolution: res, origin: grid.origin },
            safe_sq: squared_cells(c.safety_distance_m, res),
            preferred_sq: squared_cells(c.safety_distance_m + c.smoothing_margin_m, res),
            edt_cap: ((c.safety_distance_m + c.slow_clearance_m.max(c.smoothing_margin_m)) / res).ceil().min(1e9) as u32 + 2,
            settings,
            flags,
            clear_sq: Vec::with_capacity(w * h),
            field: DistanceField::default(),
            edt: EdtScratch::default(),
            overlay: Vec::new(),
            overlay_next: Vec::new(),
            needs_full: true,
            changed: Vec::new(),
            window_sq: Vec::new(),
            window_obstacle: Vec::new(),
            candidates: Vec::new(),
            cells: Vec::new(),
            finish: FinishBuffers::default(),
            info: PlanInfo::default(),
        })
    }

    /// The grid's placement.
    pub fn frame(&self) -> GridFrame {
        self.frame
    }

    /// The settings.
    pub fn settings(&self) -> &PlanSettings {
        &self.settings
    }

    /// Replaces the overlay obstacle cells (indices into the grid). Records which cells changed,
    /// so the next plan re-inflates only around them; an unchanged overlay keeps the field.
    /// Allocates only when the overlay is larger than any before.
    pub fn set_overlay(&mut self, cells: &[usize]) {
        let n = self.flags.len();
        let mut new = std::mem::take(&mut self.overlay_next);
        new.clear();
        new.extend(cells.iter().copied().filter(|&i| i < n));
        new.sort_unstable();
        new.dedup();
        if new == self.overlay {
            self.overlay_next = new;
            return;
        }
        for &i in &self.overlay {
            self.flags[i] &= !OVERLAY_OBSTACLE;
        }
        for &i in &new {
            self.flags[i] |= OVERLAY_OBSTACLE;
        }
        // The symmetric difference of the two sorted sets: the cells that changed.
        let (old, mut a, mut b) = (&self.overlay, 0, 0);
        loop {
            let take_old = match (old.get(a), new.get(b)) {
                (None, None) => break,
                (Some(x), Some(y)) if x == y => {
                    a += 1;
                    b += 1;
                    continue;
                }
                (Some(x), Some(y)) => x < y,
                (Some(_), None) => true,
                (None, Some(_)) => false,
            };
            if take_old {
                self.changed.push(old[a]);
                a += 1;
            } else {
                self.changed.push(new[b]);
                b += 1;
            }
        }
        self.overlay_next = std::mem::replace(&mut self.overlay, new);
    }

    /// Forces the next plan to rebuild inflation and field from scratch (the benchmark's full
    /// replan).
    pub fn invalidate(&mut self) {
        self.needs_full = true;
    }

    /// True when cell (ix, iy) is blocked for the robot's centre (obstacle, band, border).
    pub fn is_blocked(&self, ix: usize, iy: usize) -> bool {
        ix >= self.frame.width || iy >= self.frame.height || self.flags[iy * self.frame.width + ix] & BLOCKED != 0
    }

    /// Distance from cell (ix, iy)'s centre to the nearest obstacle cell's centre (m); exact up
    /// to safety distance + max(slow_clearance_m, smoothing_margin_m), larger beyond.
    pub fn clearance_m(&self, ix: usize, iy: usize) -> f64 {
        let d = self.clear_sq.get(iy * self.frame.width + ix).copied().unwrap_or(0);
        (d as f64).sqrt() * self.frame.resolution
    }

    /// Stage 2a: resolves the goal (off the map or in an obstacle → error; in the band → the
    /// nearest free cell within the goal tolerance) and restarts the field when it moved.
    /// Returns the goal cell and how far it moved (m).
    pub fn prepare_goal(&mut self, goal_x: f64, goal_y: f64) -> Result<(usize, f64), PlanError> {
        self.update_inflation();
        let g = self.frame.to_grid(goal_x, goal_y).ok_or(PlanError::GoalOffMap { x: goal_x, y: goal_y })?;
        let cell = self.frame.index(g);
        if self.flags[cell] & (STATIC_OBSTACLE | OVERLAY_OBSTACLE) != 0 {
            return Err(PlanError::GoalInObstacle { x: goal_x, y: goal_y });
        }
        let tolerance = self.settings.config.goal_tolerance_m;
        let (goal, moved) = self.nearest_free(g, tolerance).ok_or(PlanError::GoalBlocked { x: goal_x, y: goal_y, tolerance_m: tolerance })?;
        if self.field.goal() != Some(goal) {
            self.field.reset(self.frame.width, &self.flags, goal);
        }
        Ok((goal, moved))
    }

    /// Stage 2b: aligns the start (thesis §7: the nearest free cell, within twice the safety
    /// distance, that the goal reaches) and expands the field until it is settled.
    /// Returns the start cell and how far it moved (m).
    pub fn prepare_start(&mut self, start_x: f64, start_y: f64) -> Result<(usize, f64), PlanError> {
        let s = self.frame.to_grid(start_x, start_y).ok_or(PlanError::StartOffMap { x: start_x, y: start_y })?;
        let cell = self.frame.index(s);
        if self.flags[cell] & BLOCKED == 0 {
            return if self.field.expand_until(Some(cell)) { Ok((cell, 0.0)) } else { Err(PlanError::NoPath) };
        }
        let search = 2.0 * self.settings.config.safety_distance_m;
        self.collect_free(s, search);
        let mut found_free = false;
        for k in 0..self.candidates.len() {
            let (d2, c) = self.candidates[k];
            found_free = true;
            if self.field.expand_until(Some(c)) {
                return Ok((c, (d2 as f64).sqrt() * self.frame.resolution));
            }
        }
        if found_free { Err(PlanError::NoPath) } else { Err(PlanError::StartBlocked { x: start_x, y: start_y, search_m: search }) }
    }

    /// Stage 3: the cell path by steepest descent from `start` (into `self.cells`).
    pub fn descend(&mut self, start: usize) -> Result<(), PlanError> {
        if self.field.descend(&self.flags, start, &mut self.cells) {
            Ok(())
        } else {
            Err(PlanError::NoPath)
        }
    }

    /// The last cell path as (ix, iy), start first.
    pub fn cell_path(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.cells.iter().map(|&i| (i % self.frame.width, i / self.frame.width))
    }

    /// Cells the field has settled (all reachable ones after [`Planner::complete_field`]).
    pub fn settled_cells(&self) -> usize {
        self.field.settled_count()
    }

    /// Expands the field over everything the goal reaches.
    pub fn complete_field(&mut self) {
        self.field.expand_until(None);
    }

    /// The nearest unblocked cell to grid point `g` within `radius_m`, and its distance (m).
    fn nearest_free(&mut self, g: (f64, f64), radius_m: f64) -> Option<(usize, f64)> {
        let cell = self.frame.index(g);
        if self.flags[cell] & BLOCKED == 0 {
            return Some((cell, 0.0));
        }
        self.collect_free(g, radius_m);
        self.candidates.first().map(|&(d2, c)| (c, (d2 as f64).sqrt() * self.frame.resolution))
    }

    /// Unblocked cells within `radius_m` of `g`'s cell, nearest first (squared cell distance).
    fn collect_free(&mut self, g: (f64, f64), radius_m: f64) {
        self.candidates.clear();
        let r = (radius_m / self.frame.resolution).floor() as i64;
        let (cx, cy) = (g.0.floor() as i64, g.1.floor() as i64);
        let (w, h) = (self.frame.width as i64, self.frame.height as i64);
        for iy in (cy - r).max(0)..=(cy + r).min(h - 1) {
            for ix in (cx - r).max(0)..=(cx + r).min(w - 1) {
                let d2 = ((ix - cx).pow(2) + (iy - cy).pow(2)) as u64;
                let i = (iy * w + ix) as usize;
                if d2 <= (r * r) as u64 && self.flags[i] & BLOCKED == 0 {
                    self.candidates.push((d2, i));
                }
            }
        }
        self.candidates.sort_unstable();
    }
}
