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

/// One `robot/safety` verdict (JSON).
#[derive(Deserialize)]
struct SafetyRow {
    scan_stamp: u64,
    publish_stamp: u64,
}

/// A verdict for a scan older than this at the contact (ns) means the robot drove without a
/// current too-close check: its fault whatever the obstacle did (seen in soak seed 1 run 1:
/// perception re-published the verdict of one scan for 0.87 s with fresh publish stamps).
const STALE_VERDICT_NS: u64 = 300_000_000;

/// Marks `c` the robot's fault when the newest too-close verdict published before the contact
/// was for a scan older than [`STALE_VERDICT_NS`] while the robot moved.
fn stale_verdict(mut c: Collision, row: &TruthRow, verdicts: &[SafetyRow]) -> Collision {
    let contact = row.last_collision_stamp;
    let Some(newest) = verdicts.iter().filter(|v| v.publish_stamp <= contact).max_by_key(|v| v.publish_stamp) else { return c };
    let age = contact.saturating_sub(newest.scan_stamp);
    if age > STALE_VERDICT_NS && c.robot_speed_mps.abs() >= STANDING.0 {
        c.robot_fault = true;
        c.why = format!("{}; but the newest too-close verdict was for a scan {} ms old: the robot moved without a current check (perception stalled)", c.why, age / 1_000_000);
    }
    c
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
    let mut verdicts: Vec<SafetyRow> = Vec::new();
    file.for_each_message(|m| {
        if m.topic == "sim/truth" {
            rows.extend(m.records::<TruthRow>()?);
        } else if m.topic == "robot/safety" {
            verdicts.push(m.decode::<SafetyRow>()?);
        }
        Ok(())
    })
    .with_context(|| format!("reading sim/truth from {}", recording.display()))?;
    let mut out = Vec::new();
    let mut before: Option<&TruthRow> = None;
    for row in &rows {
        if let Some(prev) = before {
            if row.collisions > prev.collisions {
                out.push(stale_verdict(classify(scenario, prev, row), row, &verdicts));
            }
        } else if row.collisions > 0 {
            out.push(stale_verdict(classify(scenario, row, row), row, &verdicts));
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

/// One `robot/status` row (JSON), for [`stood`].
#[derive(Deserialize)]
struct StatusRow {
    stamp: u64,
    run_state: u8,
    reason: u32,
}

/// How long a run stood blocked, per reason: (reason's name, seconds, times it began), longest
/// first. Why a failed run ran out of time (soak seed 1 run 2, main 0c70476: 144 `blind` stops,
/// 28.7 s in all, under 1.2 % lost lidar lines).
pub fn stood(recording: &Path) -> Result<Vec<(String, f64, usize)>> {
    let file = recording::McapFile::open(recording)?;
    let mut rows: Vec<StatusRow> = Vec::new();
    file.for_each_message(|m| {
        if m.topic == "robot/status" {
            rows.push(m.decode::<StatusRow>()?);
        }
        Ok(())
    })
    .with_context(|| format!("reading robot/status from {}", recording.display()))?;
    Ok(stood_in(&rows))
}

fn stood_in(rows: &[StatusRow]) -> Vec<(String, f64, usize)> {
    let blocked = shared_types::RunState::Blocked as u8;
    let mut out: Vec<(String, f64, usize)> = Vec::new();
    let mut before: Option<(u8, u32)> = None;
    for w in rows.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a.run_state == blocked {
            let name = shared_types::channels::status::reason::name(a.reason).to_string();
            let began = before != Some((a.run_state, a.reason));
            let dt = b.stamp.saturating_sub(a.stamp) as f64 * 1e-9;
            match out.iter_mut().find(|e| e.0 == name) {
                Some(e) => {
                    e.1 += dt;
                    e.2 += usize::from(began);
                }
                None => out.push((name, dt, 1)),
            }
        }
        before = Some((a.run_state, a.reason));
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn time_stood_is_summed_per_reason_with_the_stops_counted() {
        let r = |t: u64, run_state: u8, reason: u32| StatusRow { stamp: t * 100_000_000, run_state, reason };
        // Following, blind 0.2 s, following, blind 0.3 s, too close 0.1 s, following.
        let rows = [r(0, 2, 0), r(1, 3, 10), r(3, 2, 0), r(4, 3, 10), r(7, 3, 5), r(8, 2, 0)];
        let s = stood_in(&rows);
        assert_eq!(s.len(), 2, "{s:?}");
        assert_eq!((s[0].0.as_str(), s[0].2), ("blind", 2));
        assert!((s[0].1 - 0.5).abs() < 1e-9 && (s[1].1 - 0.1).abs() < 1e-9, "{s:?}");
    }

    fn row(contact_ns: u64) -> TruthRow {
        TruthRow { stamp: contact_ns + 5_000_000, x: 0.0, y: 0.0, theta: 0.0, v: 0.1, omega: 0.0, collisions: 1, last_collision_stamp: contact_ns, scenario_time_s: 20.0 }
    }

    #[test]
    fn a_contact_under_a_stale_too_close_verdict_is_the_robots_fault() {
        let not_robot = || Collision { t_s: 20.0, at: [0.0, 0.0], with: "obstacle `m`".into(), robot_speed_mps: 0.1, robot_fault: false, why: "`m` came at the robot".into() };
        let t = 10_000_000_000;
        // The same scan's verdict re-published up to the contact: 600 ms old.
        let stale = [SafetyRow { scan_stamp: t - 600_000_000, publish_stamp: t - 10_000_000 }];
        let c = stale_verdict(not_robot(), &row(t), &stale);
        assert!(c.robot_fault && c.why.contains("600 ms old"), "{c:?}");
        // A current verdict (80 ms) leaves the verdict as it was.
        let fresh = [SafetyRow { scan_stamp: t - 80_000_000, publish_stamp: t - 10_000_000 }, SafetyRow { scan_stamp: t, publish_stamp: t + 50_000_000 }];
        assert!(!stale_verdict(not_robot(), &row(t), &fresh).robot_fault);
        // A standing robot is not blamed for it.
        let standing = Collision { robot_speed_mps: 0.0, ..not_robot() };
        assert!(!stale_verdict(standing, &row(t), &stale).robot_fault);
    }
}
