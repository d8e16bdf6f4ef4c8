//! Commands from the page, parsed and checked before anything is sent: finite numbers, inside the
//! map, a pose whose footprint is free, a goal the planner can reach; and a rate limit.
//! A refused command sends nothing (issue #14: "bad requests get a 4xx and nothing moves").

use std::time::Instant;

use perception::plan::{PlanError, PlanSettings, Planner};
use serde::Deserialize;
use shared_types::channels::{CommandKind, TimedPath};
use shared_types::config::RobotConfig;
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

/// A refused command: the HTTP status and the reason shown to the operator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct Invalid {
    /// 400 malformed, 422 well-formed but not doable, 501 not built yet.
    pub status: u16,
    /// What is wrong, naming the field or the place.
    pub message: String,
}

fn invalid(status: u16, message: impl Into<String>) -> Invalid {
    Invalid { status, message: message.into() }
}

/// A command as the page sends it: `{"kind": "goal", "x": 2.0, "y": 4.0, "theta": 0.0}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Body {
    kind: String,
    x: Option<f64>,
    y: Option<f64>,
    theta: Option<f64>,
}

/// A parsed command: the kind and, for goal and initial pose, the pose in `map`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parsed {
    /// What to send on `robot/command`.
    pub kind: CommandKind,
    /// The pose for `SetGoal` / `SetInitialPose` (zero for the others).
    pub pose_in_map: Pose2,
}

/// Parses the JSON body of `POST /api/command`; the numbers are checked to be finite here.
pub fn parse(body: &[u8]) -> Result<Parsed, Invalid> {
    let body: Body = serde_json::from_slice(body).map_err(|e| invalid(400, format!("bad command JSON: {e}")))?;
    let pose = |body: &Body| -> Result<Pose2, Invalid> {
        let mut values = [0.0; 3];
        for (value, (name, field)) in values.iter_mut().zip([("x", body.x), ("y", body.y), ("theta", body.theta)]) {
            let v = field.ok_or_else(|| invalid(400, format!("`{}` needs `{name}` (m, m, rad)", body.kind)))?;
            if !v.is_finite() {
                return Err(invalid(400, format!("`{name}` must be a finite number, got {v}")));
            }
            *value = v;
        }
        Ok(Pose2::new(values[0], values[1], values[2]))
    };
    let no_pose = |body: &Body| -> Result<Pose2, Invalid> {
        if body.x.is_some() || body.y.is_some() || body.theta.is_some() {
            return Err(invalid(400, format!("`{}` takes no pose", body.kind)));
        }
        Ok(Pose2::default())
    };
    let (kind, pose_in_map) = match body.kind.as_str() {
        "start" => (CommandKind::Start, no_pose(&body)?),
        "stop" => (CommandKind::Stop, no_pose(&body)?),
        "reset" => (CommandKind::Reset, no_pose(&body)?),
        "goal" => (CommandKind::SetGoal, pose(&body)?),
        "pose" => (CommandKind::SetInitialPose, pose(&body)?),
        // The place for the teleop pad: rt-loop's Manual state and deadman exist (issue #12), the
        // console's pad (hold-to-drive, stop on release or a lost connection) does not yet.
        "teleop" => return Err(invalid(501, "the console cannot drive in rt-loop's Manual state yet; use `robot teleop`")),
        other => return Err(invalid(400, format!("unknown command kind `{other}` (start, stop, reset, goal, pose)"))),
    };
    Ok(Parsed { kind, pose_in_map })
}

/// The map and the robot, for checking poses and goals.
pub struct Validator {
    grid: OccupancyGrid,
    planner: Planner,
    /// Footprint rectangle in `base`: x from..to, y from..to (m).
    footprint: [f64; 4],
    path: Box<TimedPath>,
}

impl Validator {
    /// A validator for `grid` with the planner of perception's `[planner]` table.
    pub fn new(grid: OccupancyGrid, settings: PlanSettings, robot: &RobotConfig) -> Result<Validator, PlanError> {
        let planner = Planner::new(&grid, settings)?;
        let g = &robot.geometry;
        let footprint = [g.footprint_center_x_m - g.length_m / 2.0, g.footprint_center_x_m + g.length_m / 2.0, -g.width_m / 2.0, g.width_m / 2.0];
        Ok(Validator { grid, planner, footprint, path: Box::new(TimedPath::EMPTY) })
    }

    /// The robot's footprint is on the map and covers no occupied or unknown cell.
    pub fn check_pose(&self, what: &str, pose: Pose2) -> Result<(), Invalid> {
        if !self.grid.contains(pose.x, pose.y) {
            return Err(invalid(422, format!("{what} ({:.3}, {:.3}) m lies outside the map", pose.x, pose.y)));
        }
        let step = self.grid.resolution.max(0.005);
        let [x0, x1, y0, y1] = self.footprint;
        let steps = |from: f64, to: f64| ((to - from) / step).ceil().max(1.0) as usize;
        let (nx, ny) = (steps(x0, x1), steps(y0, y1));
        for i in 0..=nx {
            for j in 0..=ny {
                let bx = x0 + (x1 - x0) * i as f64 / nx as f64;
                let by = y0 + (y1 - y0) * j as f64 / ny as f64;
                let (mx, my) = pose.transform_point(bx, by);
                let (ix, iy) = self.grid.cell_of(mx, my);
                match self.grid.get(ix, iy) {
                    None => return Err(invalid(422, format!("{what}: the footprint reaches off the map at ({mx:.3}, {my:.3}) m"))),
                    Some(v) if !(0..50).contains(&v) => {
                        let thing = if v < 0 { "unknown space" } else { "a wall" };
                        return Err(invalid(422, format!("{what} is not free: the footprint overlaps {thing} at ({mx:.3}, {my:.3}) m")));
                    }
                    Some(_) => {}
                }
            }
        }
        Ok(())
    }

    /// Checks a goal: a free pose and reachable from `from` (the robot's pose) on the static map.
    /// Returns a note when reachability could not be checked (no pose known, or the robot's own
    /// pose is not plannable); the goal is then sent, and perception's NO_PATH tells the rest.
    pub fn check_goal(&mut self, goal: Pose2, from: Option<Pose2>) -> Result<Option<String>, Invalid> {
        self.check_pose("goal", goal)?;
        let Some(from) = from else {
            return Ok(Some("reachability not checked: no robot pose yet".into()));
        };
        match self.planner.plan(from, goal, 1, Stamp::now(), &mut self.path) {
            Ok(_) => Ok(None),
            Err(PlanError::NoPath) => Err(invalid(422, format!("goal ({:.3}, {:.3}) m is unreachable from the robot's pose: the free space is split", goal.x, goal.y))),
            Err(e @ (PlanError::GoalOffMap { .. } | PlanError::GoalInObstacle { .. } | PlanError::GoalBlocked { .. })) => Err(invalid(422, e.to_string())),
            Err(e) => Ok(Some(format!("reachability not checked: {e}"))),
        }
    }
}

/// A token bucket: `burst` commands at once, `per_second` sustained.
#[derive(Debug)]
pub struct RateLimit {
    tokens: f64,
    burst: f64,
    per_second: f64,
    last: Instant,
}

impl RateLimit {
    /// A full bucket.
    pub fn new(burst: u32, per_second: f64) -> RateLimit {
        RateLimit { tokens: f64::from(burst), burst: f64::from(burst), per_second, last: Instant::now() }
    }

    /// Takes one token if there is one.
    pub fn allow(&mut self, now: Instant) -> bool {
        let elapsed = now.saturating_duration_since(self.last).as_secs_f64();
        self.last = now;
        self.tokens = (self.tokens + elapsed * self.per_second).min(self.burst);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn parses_and_refuses_with_reasons() {
        assert_eq!(parse(br#"{"kind":"start"}"#).unwrap().kind, CommandKind::Start);
        let goal = parse(br#"{"kind":"goal","x":1.5,"y":2,"theta":-0.5}"#).unwrap();
        assert_eq!((goal.kind, goal.pose_in_map), (CommandKind::SetGoal, Pose2::new(1.5, 2.0, -0.5)));
        let e = parse(br#"{"kind":"goal","x":1.5,"y":2}"#).unwrap_err();
        assert_eq!(e.status, 400);
        assert!(e.message.contains("theta"), "{e}");
        assert!(parse(br#"{"kind":"goal","x":1e999,"y":2,"theta":0}"#).unwrap_err().message.contains("bad command JSON"));
        assert!(parse(br#"{"kind":"fly"}"#).unwrap_err().message.contains("unknown command kind `fly`"));
        assert!(parse(br#"{"kind":"start","x":1}"#).unwrap_err().message.contains("takes no pose"));
        assert!(parse(br#"{"kind":"start","speed":1}"#).unwrap_err().message.contains("unknown field"));
        assert_eq!(parse(br#"{"kind":"teleop"}"#).unwrap_err().status, 501);
        assert_eq!(parse(b"not json").unwrap_err().status, 400);
    }

    #[test]
    fn rate_limit_refills() {
        let t0 = Instant::now();
        let mut limit = RateLimit::new(3, 2.0);
        assert!((0..3).all(|_| limit.allow(t0)));
        assert!(!limit.allow(t0));
        assert!(limit.allow(t0 + Duration::from_millis(600)));
        assert!(!limit.allow(t0 + Duration::from_millis(600)));
    }
}
