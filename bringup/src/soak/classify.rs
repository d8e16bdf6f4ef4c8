//! What a soak run collided with and whose fault it was, from its recording (`sim/truth` at
//! 100 Hz) and its scenario (where each obstacle was at that time). A moving obstacle that
//! drives into a robot standing still, or a box that appears where the robot is, is not the
//! robot's fault; everything else is.

use std::path::Path;

use anyhow::{Context, Result};
use serde::Deserialize;
use shared_types::Pose2;
use sim::scenario::Scenario;

/// One contact.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Collision {
    /// Scenario time the contact began (s).
    pub t_s: f64,
    /// Where the robot was (x, y in map, m).
    pub at: [f64; 2],
    /// A wall of the map, or the obstacle's name.
    pub with: String,
    /// The robot's true speed just before (m/s).
    pub robot_speed_mps: f64,
    /// False when an obstacle drove into the standing robot or appeared on it.
    pub robot_fault: bool,
    /// Why, in words.
    pub why: String,
}

/// One `sim/truth` row (the recorder's column batch).
#[derive(Deserialize)]
struct TruthRow {
    stamp: u64,
    x: f64,
    y: f64,
    theta: f64,
    v: f64,
    omega: f64,
    collisions: u32,
    last_collision_stamp: u64,
    scenario_time_s: f64,
}

/// Below this the robot counts as standing (m/s, rad/s): under a tenth of the fast run's
/// 0.225 m/s, what is left of a stop while it brakes.
const STANDING: (f64, f64) = (0.02, 0.1);
/// An obstacle moving at least this fast (m/s) drove into what it hit.
const MOVING_MPS: f64 = 0.05;

/// Every contact of the run recorded at `recording`, classified against `scenario`.
pub fn collisions(recording: &Path, scenario: &Scenario) -> Result<Vec<Collision>> {
    let file = recording::McapFile::open(recording)?;
    let mut rows: Vec<TruthRow> = Vec::new();
    file.for_each_message(|m| {
        if m.topic == "sim/truth" {
            rows.extend(m.records::<TruthRow>()?);
        }
        Ok(())
    })
    .with_context(|| format!("reading sim/truth from {}", recording.display()))?;
    let mut out = Vec::new();
    let mut before: Option<&TruthRow> = None;
    for row in &rows {
        if let Some(prev) = before {
            if row.collisions > prev.collisions {
                out.push(classify(scenario, prev, row));
            }
        } else if row.collisions > 0 {
            out.push(classify(scenario, row, row));
        }
        before = Some(row);
    }
    Ok(out)
}

fn classify(scenario: &Scenario, prev: &TruthRow, row: &TruthRow) -> Collision {
    let t = row.scenario_time_s - row.stamp.saturating_sub(row.last_collision_stamp) as f64 * 1e-9;
    let pose = Pose2::new(row.x, row.y, row.theta);
    let pose_before = Pose2::new(prev.x, prev.y, prev.theta);
    let world = &scenario.world;
    let with = world.footprint_blocked(pose, t).or_else(|| world.footprint_blocked(pose_before, t)).unwrap_or_else(|| {
        // The contact may have ended by the sample: name the nearest thing.
        world
            .placed_at(t)
            .map(|(o, p)| (world.footprint().distance_to(pose, &p), o.name.clone()))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .filter(|(d, _)| *d < 0.05)
            .map(|(_, n)| format!("obstacle `{n}`"))
            .unwrap_or_else(|| "a wall of the map (or leaves the map)".to_string())
    });
    let standing = prev.v.abs() < STANDING.0 && prev.omega.abs() < STANDING.1;
    let obstacle = scenario.world.obstacles().iter().find(|o| with == format!("obstacle `{}`", o.name));
    let (robot_fault, why) = match obstacle {
        Some(o) if (t - o.appear_s).abs() < 0.3 => (false, format!("`{}` appeared on the robot", o.name)),
        Some(o) if standing && obstacle_speed(o, t) >= MOVING_MPS => {
            (false, format!("`{}` ({:.2} m/s) drove into the robot standing ({:.3} m/s)", o.name, obstacle_speed(o, t), prev.v.abs()))
        }
        Some(o) if obstacle_speed(o, t) >= MOVING_MPS => {
            // Both moved: whoever closed the gap faster did it (a robot braking in a too-close
            // stop cannot get out of the way of a faster disc coming at it).
            let (robot_closing, obstacle_closing) = closing_speeds(o, pose_before, prev.v, t);
            if obstacle_closing > robot_closing.max(STANDING.0) {
                (false, format!("`{}` came at the robot at {obstacle_closing:.2} m/s while the robot closed at {robot_closing:.3} m/s", o.name))
            } else {
                (true, format!("the robot drove into `{}` (closing at {robot_closing:.3} m/s, the obstacle at {obstacle_closing:.2} m/s)", o.name))
            }
        }
        _ if standing => (true, "the robot stood, but nothing moved into it".to_string()),
        _ => (true, format!("the robot drove into it at {:.3} m/s", prev.v.abs())),
    };
    Collision { t_s: t, at: [pose.x, pose.y], with, robot_speed_mps: prev.v, robot_fault, why }
}

/// How fast the robot (at `pose`, forward speed `v`) and the obstacle each moved towards the
/// other around time `t` (m/s, along the line between the robot and the obstacle's centre).
fn closing_speeds(o: &sim::world::Obstacle, pose: Pose2, v: f64, t: f64) -> (f64, f64) {
    let (Some(a), Some(b)) = (o.centre(t - 0.05), o.centre(t + 0.05)) else { return (v.abs(), 0.0) };
    let (dx, dy) = ((a.0 + b.0) * 0.5 - pose.x, (a.1 + b.1) * 0.5 - pose.y);
    let d = dx.hypot(dy).max(1e-6);
    let (ux, uy) = (dx / d, dy / d);
    let robot = v * (pose.theta.cos() * ux + pose.theta.sin() * uy);
    let obstacle = -((b.0 - a.0) * ux + (b.1 - a.1) * uy) / 0.1;
    (robot, obstacle)
}

/// The obstacle's speed around time `t` (m/s), from its waypoints.
fn obstacle_speed(o: &sim::world::Obstacle, t: f64) -> f64 {
    match (o.centre(t - 0.05), o.centre(t + 0.05)) {
        (Some(a), Some(b)) => (b.0 - a.0).hypot(b.1 - a.1) / 0.1,
        _ => 0.0,
    }
}
