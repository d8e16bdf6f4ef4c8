//! The trajectory generator of thesis §8: the timed path as a lookup table, a set point that
//! advances with time, and "hold" while the set point is too far ahead of the robot.
//! Real-time safe after [`Trajectory::new`]: the path lives in one preallocated buffer and a new
//! plan is copied into it.

use shared_types::channels::TimedPath;
use shared_types::Pose2;

/// Walks at most this many points when looking ahead, so one cycle's work stays bounded.
const MAX_LOOKAHEAD_STEPS: usize = 2000;

/// The path in force and where on it the set point is.
#[derive(Debug)]
pub struct Trajectory {
    path: Box<TimedPath>,
    /// Path time of the set point, s.
    time: f64,
    /// The point at or before `time`.
    index: usize,
    hold_distance_m: f64,
}

impl Trajectory {
    /// An empty generator (allocates the path buffer; configure only).
    pub fn new(hold_distance_m: f64) -> Trajectory {
        Trajectory { path: Box::new(TimedPath::EMPTY), time: 0.0, index: 0, hold_distance_m }
    }

    /// True when a path is loaded.
    pub fn has_path(&self) -> bool {
        self.path.plan_id != 0
    }

    /// The plan in force (0: none).
    pub fn plan_id(&self) -> u64 {
        self.path.plan_id
    }

    /// θ_begin and θ_end of the plan.
    pub fn headings(&self) -> (f64, f64) {
        (self.path.theta_begin, self.path.theta_end)
    }

    /// The heading Aligning turns to: θ_begin at the path's start, else the tangent where the
    /// set point continues (a new plan, a resume after LOST).
    pub fn align_heading(&self) -> f64 {
        if self.index == 0 {
            self.path.theta_begin
        } else {
            self.tangent()
        }
    }

    /// Index of the point at or before the set point.
    pub fn index(&self) -> usize {
        self.index
    }

    fn len(&self) -> usize {
        (self.path.len as usize).min(self.path.points.len())
    }

    fn point(&self, i: usize) -> (f64, f64) {
        let p = self.path.points[i];
        (p.x, p.y)
    }

    /// Loads a checked plan (`TimedPath::check` passed) and puts the set point on the path point
    /// nearest `model`: a replan mid-run continues from where the robot is, without a jump.
    pub fn load(&mut self, path: &TimedPath, model: Pose2) {
        *self.path = *path;
        self.restart_at_nearest(model);
    }

    /// Puts the set point on the point nearest `model` (a start, or a new plan).
    pub fn restart_at_nearest(&mut self, model: Pose2) {
        let mut best = (f64::INFINITY, 0usize);
        for i in 0..self.len() {
            let (x, y) = self.point(i);
            // Squared distance: the comparison is the same and `hypot` is 10× slower.
            let d = (x - model.x) * (x - model.x) + (y - model.y) * (y - model.y);
            if d < best.0 {
                best = (d, i);
            }
        }
        self.index = best.1;
        self.time = self.path.points[best.1].t;
    }

    /// Advances the set point by `dt` unless it is more than the hold distance ahead of `model`
    /// (thesis §8 "hold": the set point waits until the robot catches up).
    pub fn advance(&mut self, dt: f64, model: Pose2) {
        if !self.has_path() {
            return;
        }
        let (x, y) = self.set_point();
        if (x - model.x).hypot(y - model.y) > self.hold_distance_m {
            return;
        }
        let last = self.len() - 1;
        self.time = (self.time + dt).min(self.path.points[last].t);
        while self.index < last && self.path.points[self.index + 1].t <= self.time {
            self.index += 1;
        }
    }

    /// True when the set point has reached the last point.
    pub fn finished(&self) -> bool {
        self.has_path() && self.index + 1 >= self.len()
    }

    /// The last point (the goal position).
    pub fn end(&self) -> (f64, f64) {
        self.point(self.len().saturating_sub(1))
    }

    /// The set point: linear between the points around the path time.
    pub fn set_point(&self) -> (f64, f64) {
        let i = self.index;
        if i + 1 >= self.len() {
            return self.point(i);
        }
        let (a, b) = (self.path.points[i], self.path.points[i + 1]);
        let span = b.t - a.t;
        let f = if span > 0.0 { ((self.time - a.t) / span).clamp(0.0, 1.0) } else { 1.0 };
        (a.x + f * (b.x - a.x), a.y + f * (b.y - a.y))
    }

    /// The path point `distance` beyond the set point along the path (the end when closer).
    pub fn lookahead(&self, distance: f64) -> (f64, f64) {
        let mut from = self.set_point();
        let mut left = distance;
        let last = self.len().saturating_sub(1);
        let mut i = self.index + 1;
        let mut steps = 0;
        while i <= last && steps < MAX_LOOKAHEAD_STEPS {
            let to = self.point(i);
            let d = (to.0 - from.0).hypot(to.1 - from.1);
            if d >= left && d > 0.0 {
                let f = left / d;
                return (from.0 + f * (to.0 - from.0), from.1 + f * (to.1 - from.1));
            }
            left -= d;
            from = to;
            i += 1;
            steps += 1;
        }
        from
    }

    /// Heading of the path at the set point (the first segment of non-zero length from it).
    pub fn tangent(&self) -> f64 {
        let (x, y) = self.point(self.index);
        let last = self.len().saturating_sub(1);
        for i in self.index + 1..=last.min(self.index + MAX_LOOKAHEAD_STEPS) {
            let (nx, ny) = self.point(i);
            if (nx - x).hypot(ny - y) > 1e-6 {
                return (ny - y).atan2(nx - x);
            }
        }
        self.path.theta_end
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use shared_types::channels::PathPoint;

    /// A straight timed path from (0,0) along +x, `n` points 1 cm apart at `speed`.
    pub(crate) fn straight(plan_id: u64, n: usize, speed: f64) -> Box<TimedPath> {
        let mut p = Box::new(TimedPath::EMPTY);
        p.plan_id = plan_id;
        p.len = n as u32;
        for i in 0..n {
            p.points[i] = PathPoint { x: 0.01 * i as f64, y: 0.0, t: 0.01 * i as f64 / speed };
        }
        p.goal = Pose2::new(0.01 * (n - 1) as f64, 0.0, 0.5);
        p.theta_end = 0.5;
        p
    }

    #[test]
    fn set_point_moves_with_time_and_holds_when_ahead() {
        let mut t = Trajectory::new(0.05);
        t.load(&straight(1, 101, 0.02), Pose2::default());
        for _ in 0..1000 {
            t.advance(0.001, Pose2::new(t.set_point().0, 0.0, 0.0));
        }
        assert!((t.set_point().0 - 0.02).abs() < 1e-9, "{:?}", t.set_point());
        // The robot stays at 0: the set point runs to 5 cm ahead and holds there.
        for _ in 0..10_000 {
            t.advance(0.001, Pose2::default());
        }
        let x = t.set_point().0;
        assert!(x > 0.05 && x < 0.0501, "{x}");
    }

    #[test]
    fn new_plan_continues_from_the_nearest_point() {
        let mut t = Trajectory::new(0.05);
        t.load(&straight(1, 101, 0.02), Pose2::default());
        t.load(&straight(2, 101, 0.02), Pose2::new(0.423, 0.01, 0.0));
        assert_eq!((t.plan_id(), t.index()), (2, 42));
        assert!((t.set_point().0 - 0.42).abs() < 1e-12);
    }

    #[test]
    fn lookahead_tangent_and_end() {
        let mut t = Trajectory::new(0.05);
        t.load(&straight(1, 11, 0.02), Pose2::default());
        assert!((t.lookahead(0.035).0 - 0.035).abs() < 1e-12);
        assert_eq!(t.lookahead(1.0), (0.1, 0.0));
        assert_eq!(t.tangent(), 0.0);
        for _ in 0..10_000 {
            t.advance(0.001, Pose2::new(t.set_point().0, 0.0, 0.0));
        }
        assert!(t.finished());
        assert_eq!(t.end(), (0.1, 0.0));
        assert_eq!(t.tangent(), 0.5, "at the end the tangent is θ_end");
    }
}
