//! From the cell path to the payload: smoothing (stage 4), time law (stage 5), output (stage 6),
//! and [`Planner::plan`], which runs every stage in order.

use shared_types::channels::{PathPoint, TimedPath, PATH_CAPACITY};
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

use super::planner::{PlanInfo, Planner};
use super::smooth::{polyline_length, pull_string, resample_clear, smooth, Clearance, GridPoint};
use super::timing::time_law;
use super::PlanError;

impl Planner {
    /// Stage 4: string pulling, smoothing, resampling of the last cell path. `start` / `goal` are
    /// the exact end points in grid units when they were not moved (they then replace the cell
    /// centres at the ends; each lies in its end cell, so the first and last segment stay clear).
    pub fn smooth_path(&mut self, start: Option<GridPoint>, goal: Option<GridPoint>) -> Result<(), PlanError> {
        let f = &mut self.finish;
        let frame = self.frame;
        f.raw.clear();
        f.raw.extend(start);
        f.raw.extend(self.cells.iter().map(|&i| frame.centre(i)));
        f.raw.extend(goal);
        let view = Clearance { width: frame.width, height: frame.height, flags: &self.flags, clear_sq: &self.clear_sq };
        pull_string(&view, &f.raw, self.preferred_sq, &mut f.pulled);
        let c = &self.settings.config;
        let res = frame.resolution;
        if !resample_clear(&view, &f.pulled, c.smoothing_spacing_m / res, usize::MAX, self.safe_sq, &mut f.scratch, &mut f.coarse) {
            return Err(PlanError::PathTooComplex { corners: f.pulled.len() });
        }
        smooth(&view, &mut f.coarse, c.smoothing_iterations as usize, self.safe_sq);
        if !resample_clear(&view, &f.coarse, c.path_spacing_m / res, PATH_CAPACITY, self.safe_sq, &mut f.scratch, &mut f.fine) {
            return Err(PlanError::PathTooComplex { corners: f.coarse.len() });
        }
        Ok(())
    }

    /// Stage 5: the time law over the smoothed path.
    pub fn time_path(&mut self) {
        let f = &mut self.finish;
        let res = self.frame.resolution;
        f.metres.clear();
        f.metres.extend(f.fine.iter().map(|p| (p.0 * res, p.1 * res)));
        f.clearance.clear();
        for &p in &f.fine {
            let d = self.clear_sq.get(self.frame.index(p)).copied().unwrap_or(0);
            f.clearance.push((d as f64).sqrt() * res);
        }
        self.info.time_scale = time_law(&f.metres, &f.clearance, &self.settings.limits(), &mut f.timing, &mut f.times);
    }

    /// Stage 6: writes the payload. Checks everything first, so on error `out` is untouched.
    pub fn write_path(&mut self, plan_id: u64, stamp: Stamp, goal_theta: f64, out: &mut TimedPath) -> Result<PlanInfo, PlanError> {
        let f = &self.finish;
        let n = f.fine.len();
        if !(2..=PATH_CAPACITY).contains(&n) || f.times.len() != n {
            return Err(PlanError::Internal(format!("{n} path points for a capacity of {PATH_CAPACITY}")));
        }
        if f.times.iter().any(|t| !t.is_finite()) || f.times.windows(2).any(|w| w[1] < w[0]) {
            return Err(PlanError::Internal("the time law produced decreasing or non-finite times".into()));
        }
        let heading = f
            .metres
            .windows(2)
            .find(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) > 1e-9)
            .map(|w| wrap_angle((w[1].1 - w[0].1).atan2(w[1].0 - w[0].0) + self.frame.origin.theta))
            .unwrap_or(goal_theta);
        for (slot, (&g, &t)) in out.points.iter_mut().zip(f.fine.iter().zip(&f.times)) {
            let (x, y) = self.frame.to_map(g);
            *slot = PathPoint { x, y, t };
        }
        let end = out.points[n - 1];
        out.plan_id = plan_id;
        out.stamp = stamp;
        out.goal = Pose2::new(end.x, end.y, goal_theta);
        out.theta_begin = heading;
        out.theta_end = goal_theta;
        out.len = n as u32;
        out.reserved = 0;
        let res = self.frame.resolution;
        let w = self.frame.width;
        let steps = self.cells.windows(2).map(|p| if p[0].abs_diff(p[1]) == 1 || p[0].abs_diff(p[1]) == w { 1.0 } else { std::f64::consts::SQRT_2 });
        self.info.cell_path_cells = self.cells.len();
        self.info.cell_path_length_m = steps.sum::<f64>() * res;
        self.info.length_m = polyline_length(&f.fine) * res;
        self.info.points = n;
        self.info.duration_s = f.times[n - 1];
        Ok(self.info)
    }

    /// Plans from `start` to `goal` (poses in `map`; the start's heading is not used: the follower
    /// first turns on the spot to θ_begin, thesis §8) on the map plus overlay, and fills `out`.
    /// Rebuilds inflation and field only when the overlay changed or the goal moved. On error
    /// `out` is left as it was (the caller keeps the old path).
    pub fn plan(&mut self, start: Pose2, goal: Pose2, plan_id: u64, stamp: Stamp, out: &mut TimedPath) -> Result<PlanInfo, PlanError> {
        if !start.is_finite() {
            return Err(PlanError::BadInput(format!("start pose {start:?} is not finite")));
        }
        if !goal.is_finite() {
            return Err(PlanError::BadInput(format!("goal pose {goal:?} is not finite")));
        }
        if plan_id == 0 {
            return Err(PlanError::BadInput("plan id 0 is reserved (TimedPath::check)".into()));
        }
        let (_, goal_moved) = self.prepare_goal(goal.x, goal.y)?;
        let (start_cell, start_moved) = self.prepare_start(start.x, start.y)?;
        self.descend(start_cell)?;
        let exact_start = if start_moved == 0.0 { self.frame.to_grid(start.x, start.y) } else { None };
        let exact_goal = if goal_moved == 0.0 { self.frame.to_grid(goal.x, goal.y) } else { None };
        self.smooth_path(exact_start, exact_goal)?;
        self.info = PlanInfo { start_moved_m: start_moved, goal_moved_m: goal_moved, ..PlanInfo::default() };
        self.time_path();
        self.write_path(plan_id, stamp, goal.theta, out)
    }
}
