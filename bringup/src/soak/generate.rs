//! Random scenarios for `robot soak` (issue #17 "Variety"), written as ordinary scenario files
//! (`configs/scenarios/README.md`) and checked by the simulator's own loader, so a failed run can
//! be started again with `robot run <file>`.
//!
//! What a scenario holds: a start and a goal on free cells whose footprint keeps a margin, 1–4 m
//! apart and reachable by perception's planner; 0–4 boxes beside or on the planned path, half of
//! them present from the start and half appearing later; 0–2 discs pacing across the path; and
//! the lidar faults the emulator has (lost and corrupted lines, a stall, an unplug).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use perception::plan::{PlanSettings, Planner};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::channels::{PathPoint, TimedPath};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::{Pose2, Stamp};
use sim::scenario::Scenario;

/// A map the generator draws scenarios on.
#[derive(Debug, Clone)]
pub struct SoakMap {
    /// Short name for the run lines (`lab`, `depot`).
    pub name: String,
    /// The map_server YAML.
    pub yaml: PathBuf,
}

/// One generated scenario and what it contains, for the run line.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Generated {
    /// The scenario file written.
    pub path: PathBuf,
    /// The map's short name.
    pub map: String,
    /// The scenario's seed.
    pub seed: u64,
    /// Start pose (x, y, θ).
    pub start: [f64; 3],
    /// Goal pose.
    pub goal: [f64; 3],
    /// Boxes present from the start.
    pub boxes_placed: usize,
    /// Boxes that appear during the run.
    pub boxes_appearing: usize,
    /// Discs pacing across the path.
    pub movers: usize,
    /// The lidar faults, in words (empty: none).
    pub faults: Vec<String>,
}

/// Start–goal distance, m (short enough that 20 runs take minutes, long enough to drive and turn).
const DISTANCE_M: (f64, f64) = (1.0, 4.0);
/// Clearance the start and goal footprints keep from walls (m): the planner's inflation.
const POSE_MARGIN_M: f64 = 0.12;
/// Nothing appears or paces this close to the start or the goal (m).
const KEEP_OUT_M: f64 = 0.7;
/// Where a disc's pacing ends (and it leaves), it keeps this far from every point of the route (m): beyond the
/// too-close zone of a robot passing there.
const PARK_CLEARANCE_M: f64 = 0.6;
/// How long a disc paces across the path before it leaves (s): about as long as the
/// robot needs to pass it, so it crosses the robot's way several times but a run can end.
const MOVER_ACTIVE_S: (f64, f64) = (20.0, 60.0);

/// The `kidnap` fault (issue 13) in about one run of seven: the true robot turned in place by
/// 35–90° either way at 3–12 s, nothing told (perception must notice LOST, stand, relocalise and
/// resume). A turn in place keeps the footprint where the planner's inflation put it, so the
/// kidnap itself never sets the robot into a wall. Returns the scenario's `[[faults]]` lines.
fn kidnap_fault(rng: &mut StdRng) -> Option<String> {
    if !rng.random_bool(0.15) {
        return None;
    }
    let at_s = rng.random_range(3.0..12.0);
    let turn = rng.random_range(0.6..1.6) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    Some(format!("\n[[faults]]\nkind = \"kidnap\"\nat_s = {at_s}\ndtheta = {turn}\nframe = \"robot\"\n"))
}

/// Draws scenario `index` of a soak with `seed` on `map`, writes it into `dir` and loads it back
/// with the simulator's checks. `robot` is the configuration the run uses (its geometry is the
/// footprint), `perception` its planner settings.
pub fn generate(dir: &Path, index: usize, seed: u64, map: &SoakMap, robot: &Path, perception: &Path) -> Result<Generated> {
    let robot_cfg: RobotConfig = config::load(robot)?;
    let perception_cfg: PerceptionConfig = config::load(perception)?;
    let settings = PlanSettings::new(&perception_cfg.planner, robot_cfg.geometry.track_m).map_err(|e| anyhow::anyhow!("{}: {e}", perception.display()))?;
    let scenario_seed = seed.wrapping_mul(1_000_003).wrapping_add(index as u64);
    let mut rng = StdRng::seed_from_u64(scenario_seed);
    let path = dir.join(format!("run-{:02}-{}.toml", index + 1, map.name));
    let robot_abs = std::fs::canonicalize(robot).with_context(|| format!("{}", robot.display()))?;
    let map_abs = std::fs::canonicalize(&map.yaml).with_context(|| format!("{}", map.yaml.display()))?;
    let header = |start: Pose2, goal: Pose2, seed: u64| {
        format!(
            "description = \"robot soak: run {} on {} (soak seed {seed})\"\nmap = {:?}\nrobot = {:?}\nstart = {{ x = {}, y = {}, theta = {} }}\ngoal = {{ x = {}, y = {}, theta = {} }}\nseed = {}\n\n[plant]\nrate_hz = 1000\ntime_constant_s = 0.1\nlateral_drift_per_m = 0.01\nduty_timeout_s = 0.1\non_duty_timeout = \"hold\"\n\n[encoder]\nenabled = true\n\n[lidar]\nrange_noise_m = 0.01\nmax_range_m = 5.6\n",
            index + 1, map.name, map_abs.display().to_string(), robot_abs.display().to_string(), start.x, start.y, start.theta, goal.x, goal.y, goal.theta, scenario_seed,
        )
    };
    // The empty world of the map, for drawing free poses.
    let (_, grid) = shared_types::map::load_map(&map.yaml).with_context(|| format!("{}", map.yaml.display()))?;
    let empty = sim::world::World::new(grid.clone(), Vec::new(), &robot_cfg.geometry);
    let mut planner = Planner::new(&grid, settings.clone()).map_err(|e| anyhow::anyhow!("{}: {e}", map.yaml.display()))?;
    let (lo, hi) = grid_bounds(&grid);
    let free_pose = |rng: &mut StdRng| -> Option<Pose2> {
        for _ in 0..2000 {
            let pose = Pose2::new(rng.random_range(lo.0..hi.0), rng.random_range(lo.1..hi.1), rng.random_range(-std::f64::consts::PI..std::f64::consts::PI));
            if empty.footprint_free(pose, 0.0) && empty.clearance(pose, 0.0) >= POSE_MARGIN_M {
                return Some(pose);
            }
        }
        None
    };
    let mut timed = Box::new(TimedPath::EMPTY);
    let mut chosen = None;
    for _ in 0..200 {
        let (Some(start), Some(goal)) = (free_pose(&mut rng), free_pose(&mut rng)) else { continue };
        let d = start.distance_to(&goal);
        if !(DISTANCE_M.0..=DISTANCE_M.1).contains(&d) {
            continue;
        }
        if planner.plan(start, goal, 1, Stamp::now(), &mut timed).is_ok() && timed.valid_points().len() >= 2 {
            chosen = Some((start, goal));
            break;
        }
    }
    let Some((start, goal)) = chosen else { bail!("{}: found no free, reachable start and goal {:?} m apart in 200 draws", map.yaml.display(), DISTANCE_M) };
    let route: Vec<PathPoint> = timed.valid_points().to_vec();
    let away = |x: f64, y: f64| (x - start.x).hypot(y - start.y) >= KEEP_OUT_M && (x - goal.x).hypot(y - goal.y) >= KEEP_OUT_M;
    let on_map = |x: f64, y: f64| x > lo.0 && x < hi.0 && y > lo.1 && y < hi.1;

    let mut text = header(start, goal, seed);
    let mut faults = Vec::new();
    let mut fault_lines = String::new();
    if rng.random_bool(0.3) {
        let f = rng.random_range(0.005..0.03);
        let _ = writeln!(fault_lines, "drop_line_fraction = {f}");
        faults.push(format!("drop {:.1} %", f * 100.0));
    }
    if rng.random_bool(0.3) {
        let f = rng.random_range(0.005..0.03);
        let _ = writeln!(fault_lines, "corrupt_line_fraction = {f}");
        faults.push(format!("corrupt {:.1} %", f * 100.0));
    }
    if rng.random_bool(0.15) {
        let (after, s) = (rng.random_range(50..300u64), rng.random_range(0.2..1.0));
        let _ = writeln!(fault_lines, "stall = {{ after_scans = {after}, duration_s = {s} }}");
        faults.push(format!("stall {s:.1} s after {after} scans"));
    }
    if rng.random_bool(0.1) {
        let (after, s) = (rng.random_range(50..300u64), rng.random_range(0.5..2.0));
        let _ = writeln!(fault_lines, "unplug = {{ after_scans = {after}, duration_s = {s} }}");
        faults.push(format!("unplug {s:.1} s after {after} scans"));
    }
    let kidnap = kidnap_fault(&mut rng);
    if kidnap.is_some() {
        faults.push("kidnap".into());
    }
    text.push_str("\n[emulator]\nlink_path = \"/tmp/sim-lidar\"   # robot run points it at the run's own pty link\n");
    if !fault_lines.is_empty() {
        let _ = write!(text, "\n[emulator.faults]\nseed = {scenario_seed}\n{fault_lines}");
    }
    // A top-level `[[faults]]` table, after the emulator's (it acts on the robot, not the lidar).
    text.push_str(kidnap.as_deref().unwrap_or(""));

    let (mut placed, mut appearing, mut movers) = (0, 0, 0);
    let mut blocked = grid.clone();
    let boxes = rng.random_range(0..=4usize);
    for b in 0..boxes {
        for _ in 0..50 {
            let p = route[rng.random_range(route.len() / 5..route.len() * 4 / 5).max(1).min(route.len() - 1)];
            let (tx, ty) = tangent(&route, p);
            let side = rng.random_range(-0.5..0.5);
            let (x, y) = (p.x - ty * side, p.y + tx * side);
            if !away(x, y) || !on_map(x, y) {
                continue;
            }
            let (w, h, yaw) = (rng.random_range(0.15..0.35), rng.random_range(0.15..0.35), rng.random_range(0.0..std::f64::consts::PI));
            // The goal must stay reachable with every box in place (the robot drives around
            // them; a run that can only wait for a box to go away tests nothing).
            let mut with_box = blocked.clone();
            paint_box(&mut with_box, x, y, w, h, yaw);
            let reachable = Planner::new(&with_box, settings.clone()).is_ok_and(|mut p| p.plan(start, goal, 1, Stamp::now(), &mut timed).is_ok());
            if !reachable {
                continue;
            }
            blocked = with_box;
            let appear = rng.random_bool(0.5).then(|| rng.random_range(3.0..25.0));
            let _ = write!(text, "\n[[obstacles]]\nname = \"box{}\"\nshape = \"box\"\nsize = [{w}, {h}]\nyaw = {yaw}\nat = [{x}, {y}]\n", b + 1);
            match appear {
                Some(t) => {
                    let _ = writeln!(text, "appear_s = {t}");
                    appearing += 1;
                }
                None => placed += 1,
            }
            break;
        }
    }
    for m in 0..rng.random_range(0..=2usize) {
        for _ in 0..50 {
            let p = route[rng.random_range(route.len() / 5..route.len() * 4 / 5).max(1).min(route.len() - 1)];
            if !away(p.x, p.y) {
                continue;
            }
            let (tx, ty) = tangent(&route, p);
            let (half, speed, radius) = (rng.random_range(0.5..1.0), rng.random_range(0.08..0.2), rng.random_range(0.08..0.15));
            let (ax, ay, bx, by) = (p.x - ty * half, p.y + tx * half, p.x + ty * half, p.y - tx * half);
            if !(on_map(ax, ay) && on_map(bx, by) && away(ax, ay) && away(bx, by)) {
                continue;
            }
            // Its pacing ends at the end farther from the route, which must keep clear of the
            // whole route (seed 1 run 5: parked 0.37 m from where the route bent back, the robot
            // stood in a too-close stop beside it until the timeout).
            let clearance = |x: f64, y: f64| route.iter().map(|q| (q.x - x).hypot(q.y - y)).fold(f64::INFINITY, f64::min);
            let park_at_a = clearance(ax, ay) >= clearance(bx, by);
            if clearance(ax, ay).max(clearance(bx, by)) < PARK_CLEARANCE_M {
                continue;
            }
            // Back and forth across the path at `speed` for MOVER_ACTIVE_S, starting at a random
            // point of a leg, then leaving at the end it reached, off the path. (It used to start
            // at an end and reach the other one after the random phase: a first leg of up to
            // 2 m/s, faster than anything the robot can avoid. And it used to pace for 10 minutes:
            // a scripted disc does not stop for a standing robot, so it drove through it on every
            // pass and the robot waited out the soak's timeout; seed 1 runs 5 and 9.)
            let active_s = rng.random_range(MOVER_ACTIVE_S.0..MOVER_ACTIVE_S.1);
            let leg = 2.0 * half / speed;
            let f = rng.random_range(0.0..1.0);
            let mut at_a = rng.random_bool(0.5);
            let ((fx, fy), (gx, gy)) = if at_a { ((bx, by), (ax, ay)) } else { ((ax, ay), (bx, by)) };
            let mut points = vec![format!("[0, {}, {}]", fx + (gx - fx) * f, fy + (gy - fy) * f)];
            let mut t = leg * (1.0 - f);
            loop {
                let (x, y) = if at_a { (ax, ay) } else { (bx, by) };
                points.push(format!("[{t}, {x}, {y}]"));
                if t >= active_s && at_a == park_at_a {
                    break;
                }
                t += leg;
                at_a = !at_a;
            }
            // Once there it leaves the scene (soak seed 1 run 1, main 0c70476: the robot had
            // detoured 0.3 m off the drawn route round the discs, the disc's last leg ended
            // touching it and the disc stood there, so the robot stood in a too-close stop until
            // the timeout; a disc that walks on after its pacing cannot park on the robot).
            let _ = write!(text, "\n[[obstacles]]\nname = \"mover{}\"\nshape = \"circle\"\nradius = {radius}\nwaypoints = [{}]\ndisappear_s = {t}\n", m + 1, points.join(", "));
            movers += 1;
            break;
        }
    }
    std::fs::write(&path, &text).with_context(|| format!("cannot write {}", path.display()))?;
    let scenario = Scenario::load(&path).with_context(|| format!("generated scenario {} does not load", path.display()))?.with_robot(robot_cfg);
    scenario.check_poses().with_context(|| format!("generated scenario {}", path.display()))?;
    Ok(Generated {
        path,
        map: map.name.clone(),
        seed: scenario_seed,
        start: [start.x, start.y, start.theta],
        goal: [goal.x, goal.y, goal.theta],
        boxes_placed: placed,
        boxes_appearing: appearing,
        movers,
        faults,
    })
}

/// Marks the cells under a `w` × `h` box at (x, y) rotated by `yaw` as occupied.
fn paint_box(grid: &mut shared_types::map::OccupancyGrid, x: f64, y: f64, w: f64, h: f64, yaw: f64) {
    let (s, c) = yaw.sin_cos();
    let step = grid.resolution * 0.5;
    let (nx, ny) = ((w / step).ceil() as i64, (h / step).ceil() as i64);
    for i in 0..=nx {
        for j in 0..=ny {
            let (u, v) = (-w / 2.0 + w * i as f64 / nx as f64, -h / 2.0 + h * j as f64 / ny as f64);
            let (cx, cy) = grid.cell_of(x + c * u - s * v, y + s * u + c * v);
            grid.set(cx, cy, 100);
        }
    }
}

/// The unit direction of the route at point `p` (towards the next point).
fn tangent(route: &[PathPoint], p: PathPoint) -> (f64, f64) {
    let i = route.iter().position(|q| q.x == p.x && q.y == p.y).unwrap_or(0);
    let (a, b) = if i + 1 < route.len() { (route[i], route[i + 1]) } else { (route[i.saturating_sub(1)], route[i]) };
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let n = dx.hypot(dy);
    if n > 0.0 { (dx / n, dy / n) } else { (1.0, 0.0) }
}

/// The map's extent in `map` (m), lower-left and upper-right, ignoring the map's rotation.
fn grid_bounds(grid: &shared_types::map::OccupancyGrid) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (grid.width as f64 * grid.resolution, grid.height as f64 * grid.resolution);
    ((grid.origin.x, grid.origin.y), (grid.origin.x + w, grid.origin.y + h))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn same_seed_same_scenario_and_it_loads_with_a_free_reachable_start_and_goal() {
        let configs = shared_types::config::repo_configs_dir().join("fast");
        let map = SoakMap { name: "lab".into(), yaml: configs.join("../../maps/lab.yaml") };
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (robot, perception) = (configs.join("robot.toml"), configs.join("perception.toml"));
        let one = generate(a.path(), 4, 9, &map, &robot, &perception).unwrap();
        let two = generate(b.path(), 4, 9, &map, &robot, &perception).unwrap();
        assert_eq!(std::fs::read_to_string(&one.path).unwrap(), std::fs::read_to_string(&two.path).unwrap());
        let other = generate(b.path(), 5, 9, &map, &robot, &perception).unwrap();
        assert_ne!(one.start, other.start);
        let scenario = Scenario::load(&one.path).unwrap();
        let (s, g) = (scenario.file.start.pose(), scenario.file.goal.pose());
        assert!((DISTANCE_M.0..=DISTANCE_M.1).contains(&s.distance_to(&g)));
        assert!(scenario.world.footprint_free(s, 0.0) && scenario.world.footprint_free(g, 0.0));
        assert_eq!(scenario.world.obstacles().len(), one.boxes_placed + one.boxes_appearing + one.movers);
    }

    /// Twelve generated lab scenarios (seed 1) with how many movers each drew.
    fn lab_scenarios() -> Vec<(Scenario, usize)> {
        let configs = shared_types::config::repo_configs_dir().join("fast");
        let map = SoakMap { name: "lab".into(), yaml: configs.join("../../maps/lab.yaml") };
        let dir = tempfile::tempdir().unwrap();
        let (robot, perception) = (configs.join("robot.toml"), configs.join("perception.toml"));
        (0..12)
            .map(|index| {
                let one = generate(dir.path(), index, 1, &map, &robot, &perception).unwrap();
                (Scenario::load(&one.path).unwrap(), one.movers)
            })
            .collect()
    }

    #[test]
    fn movers_never_move_faster_than_drawn() {
        let mut movers = 0;
        for (scenario, drawn) in lab_scenarios() {
            movers += drawn;
            for o in scenario.world.obstacles() {
                for k in 0..600 {
                    let t = f64::from(k) * 0.5;
                    if let (Some(a), Some(b)) = (o.centre(t), o.centre(t + 0.1)) {
                        let v = (b.0 - a.0).hypot(b.1 - a.1) / 0.1;
                        assert!(v <= 0.2 + 1e-6, "{} moves at {v:.2} m/s at {t} s", o.name);
                    }
                }
            }
        }
        assert!(movers > 0, "no mover drawn in 12 scenarios");
    }

    #[test]
    fn movers_leave_after_pacing() {
        let mut movers = 0;
        for (s, _) in lab_scenarios() {
            let (start, goal) = (s.file.start.pose(), s.file.goal.pose());
            for o in s.world.obstacles().iter().filter(|o| o.name.starts_with("mover")) {
                movers += 1;
                // Moving during the first 20 s, gone after the longest pacing + one leg.
                let a = o.centre(0.0).unwrap();
                let moved = (1..40).filter_map(|k| o.centre(f64::from(k) * 0.5)).any(|b| (b.0 - a.0).hypot(b.1 - a.1) > 0.1);
                assert!(moved, "{} does not cross in its first 20 s", o.name);
                assert!(o.at(110.0).is_none(), "{} is still there after 110 s", o.name);
                let (px, py) = o.centre(500.0).unwrap();
                assert!((px - start.x).hypot(py - start.y) >= PARK_CLEARANCE_M && (px - goal.x).hypot(py - goal.y) >= PARK_CLEARANCE_M, "{} leaves too near the start or goal", o.name);
                // Present until its last leg ends there, not before.
                let last = o.waypoints.last().unwrap().0;
                assert!(o.at(last - 0.1).is_some(), "{} leaves before its pacing ended", o.name);
            }
        }
        assert!(movers > 0, "no mover drawn in 12 scenarios");
    }
}
