//! `perception bench plan`: times every planning stage on a map and prints one JSON object.
//!
//! Each repeat is a full replan from a changed grid (inflation, field, descent, smoothing, time
//! law); the printed stage times are medians over the repeats. `--generate-floor S` plans on a
//! generated S × S m office floor at 1 cm instead of `--map` (the 25 M-cell case) and the
//! JSON also carries the process's peak resident memory (VmHWM).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use shared_types::channels::TimedPath;
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::{load_map, OccupancyGrid, FREE, OCCUPIED};
use shared_types::{Pose2, Stamp};

use perception::plan::{PlanSettings, Planner};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// map_server YAML to plan on.
    #[arg(long, required_unless_present = "generate_floor")]
    map: Option<PathBuf>,
    /// Generate an S × S m office floor at 1 cm instead of loading a map.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    generate_floor: Option<f64>,
    /// Start position `x,y` in `map` (m).
    #[arg(long, allow_hyphen_values = true)]
    start: String,
    /// Goal position `x,y` in `map` (m).
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// Safety distance (m); default `planner.safety_distance_m` of the config.
    #[arg(long, allow_negative_numbers = true)]
    inflate: Option<f64>,
    /// Text file of obstacle points `x y` (m, `map`), one per line, added as the overlay.
    #[arg(long)]
    obstacles: Option<PathBuf>,
    /// Repeats; the printed times are medians.
    #[arg(long, default_value_t = 21)]
    repeat: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Directory of `perception.toml` and `robot.toml` (default: `$ROBOT_CONFIG_DIR`, else
    /// `./configs`, else `/etc/robot`).
    #[arg(long)]
    config_dir: Option<PathBuf>,
    /// perception.toml (for `[planner]`; default: in the config directory).
    #[arg(long)]
    config: Option<PathBuf>,
    /// robot.toml (for `geometry.track_m`; default: in the config directory).
    #[arg(long)]
    robot: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config_path = config::config_file(args.config.as_deref(), args.config_dir.as_deref(), "perception.toml")?;
    let robot_path = config::config_file(args.robot.as_deref(), args.config_dir.as_deref(), "robot.toml")?;
    let perception: PerceptionConfig = config::load(&config_path)?;
    let robot: RobotConfig = config::load(&robot_path)?;
    let mut planner_config = perception.planner.clone();
    if let Some(m) = args.inflate {
        planner_config.safety_distance_m = m;
    }
    let settings = PlanSettings::new(&planner_config, robot.geometry.track_m).context("--inflate / [planner]")?;
    let start = parse_xy("--start", &args.start)?;
    let goal = parse_xy("--goal", &args.goal)?;
    if args.repeat == 0 {
        bail!("--repeat must be ≥ 1");
    }
    let (grid, map_name) = match (&args.generate_floor, &args.map) {
        (Some(side), _) => (generate_floor(*side)?, format!("generated floor {side} m")),
        (None, Some(yaml)) => (load_map(yaml)?.1, yaml.display().to_string()),
        (None, None) => bail!("give --map <yaml> or --generate-floor <metres>"),
    };
    let obstacles = match &args.obstacles {
        Some(file) => read_obstacles(file)?,
        None => Vec::new(),
    };
    let (free_cells, _, _) = grid.counts();
    let cells = grid.cells.len();
    let mut planner = Planner::new(&grid, settings)?;
    drop(grid);
    let frame = planner.frame();
    let mut overlay = Vec::with_capacity(obstacles.len());
    for &(line, (x, y)) in &obstacles {
        let g = frame.to_grid(x, y).with_context(|| format!("--obstacles line {line}: point ({x}, {y}) m lies outside the map"))?;
        overlay.push(frame.index(g));
    }
    planner.set_overlay(&overlay);
    let mut out = Box::new(TimedPath::EMPTY);
    let mut samples: [Vec<f64>; 6] = Default::default();
    let mut cpu_samples = Vec::with_capacity(args.repeat);
    let mut info = None;
    for r in 0..args.repeat {
        planner.invalidate();
        let cpu0 = thread_cpu_s();
        let t0 = Instant::now();
        planner.rebuild_inflation();
        let t1 = Instant::now();
        let (_, goal_moved) = planner.prepare_goal(goal.0, goal.1)?;
        let (start_cell, start_moved) = planner.prepare_start(start.0, start.1)?;
        let t2 = Instant::now();
        planner.descend(start_cell)?;
        let t3 = Instant::now();
        let exact_start = if start_moved == 0.0 { frame.to_grid(start.0, start.1) } else { None };
        let exact_goal = if goal_moved == 0.0 { frame.to_grid(goal.0, goal.1) } else { None };
        planner.smooth_path(exact_start, exact_goal)?;
        let t4 = Instant::now();
        planner.time_path();
        let written = planner.write_path(r as u64 + 1, Stamp::ZERO, 0.0, &mut out)?;
        let t5 = Instant::now();
        cpu_samples.push((thread_cpu_s() - cpu0) * 1e6);
        for (k, (a, b)) in [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t0, t5)].into_iter().enumerate() {
            samples[k].push(b.duration_since(a).as_secs_f64() * 1e6);
        }
        info = Some((written, start_moved, goal_moved));
    }
    let Some((info, start_moved, goal_moved)) = info else { bail!("no repeat ran") };
    out.check().map_err(|e| anyhow::anyhow!("the written path fails TimedPath::check: {e}"))?;
    let replan = replan_after_change(&mut planner, &overlay, &mut out, (start, goal), args.repeat);
    // The whole field once, for `reachable` and its cost (a replan stops when the start settles).
    planner.set_overlay(&overlay);
    planner.invalidate();
    planner.rebuild_inflation();
    planner.prepare_goal(goal.0, goal.1)?;
    let t = Instant::now();
    planner.complete_field();
    let field_full_us = t.elapsed().as_secs_f64() * 1e6;
    let reachable = planner.settled_cells();
    let [inflate, field, path, smooth, timing, total] = samples.map(median);
    let report = serde_json::json!({
        "cells": cells,
        "free_cells": free_cells,
        "reachable": reachable,
        "inflate_us": inflate,
        "field_us": field,
        "path_us": path,
        "smooth_us": smooth,
        "timing_us": timing,
        "total_us": total,
        "path_length_m": info.length_m,
        "path_points": info.points,
        "field_full_us": field_full_us,
        "replan_us": replan.as_ref().map(|r| r.0).ok(),
        "replan_cpu_us": replan.as_ref().map(|r| r.1).ok(),
        "replan_error": replan.as_ref().err().map(|e| e.to_string()),
        "total_cpu_us": median(cpu_samples),
        "load_avg_1min": load_avg(),
        "cell_path_length_m": info.cell_path_length_m,
        "duration_s": info.duration_s,
        "time_scale": info.time_scale,
        "start_moved_m": start_moved,
        "goal_moved_m": goal_moved,
        "safety_distance_m": planner.settings().config.safety_distance_m,
        "overlay_points": obstacles.len(),
        "repeat": args.repeat,
        "map": map_name,
        "peak_rss_mb": peak_rss_mb(),
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{report:#}");
    }
    Ok(())
}

/// Replans after the grid changed the way it does at run time: an obstacle point appears in
/// the middle of the current path, then leaves, alternately; each repeat runs [`Planner::plan`]
/// (windowed re-inflation, new field, descent, smoothing, time law). Returns the medians of wall
/// and CPU time (µs).
fn replan_after_change(
    planner: &mut Planner,
    base: &[usize],
    out: &mut TimedPath,
    (start, goal): ((f64, f64), (f64, f64)),
    repeat: usize,
) -> Result<(f64, f64), perception::plan::PlanError> {
    let frame = planner.frame();
    let mid = out.points[out.len as usize / 2];
    let mut changed = base.to_vec();
    changed.extend(frame.to_grid(mid.x, mid.y).map(|g| frame.index(g)));
    let (mut wall, mut cpu) = (Vec::with_capacity(repeat), Vec::with_capacity(repeat));
    for r in 0..repeat {
        let cpu0 = thread_cpu_s();
        let t0 = Instant::now();
        planner.set_overlay(if r % 2 == 0 { &changed } else { base });
        planner.plan(Pose2::new(start.0, start.1, 0.0), Pose2::new(goal.0, goal.1, 0.0), r as u64 + 1, Stamp::ZERO, out)?;
        wall.push(t0.elapsed().as_secs_f64() * 1e6);
        cpu.push((thread_cpu_s() - cpu0) * 1e6);
    }
    Ok((median(wall), median(cpu)))
}

fn median(v: Vec<f64>) -> f64 {
    shared_types::stats::median(&v).unwrap_or(f64::NAN)
}

fn parse_xy(flag: &str, text: &str) -> anyhow::Result<(f64, f64)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [x, y] => {
            let x: f64 = x.parse().with_context(|| format!("{flag} {text:?}: x is not a number"))?;
            let y: f64 = y.parse().with_context(|| format!("{flag} {text:?}: y is not a number"))?;
            if !(x.is_finite() && y.is_finite()) {
                bail!("{flag} {text:?}: x and y must be finite");
            }
            Ok((x, y))
        }
        _ => bail!("{flag} {text:?}: expected `x,y` in metres"),
    }
}

/// `x y` per line (m); blank lines and `#` comments are skipped. Returns (line number, point).
fn read_obstacles(file: &Path) -> anyhow::Result<Vec<(usize, (f64, f64))>> {
    let text = std::fs::read_to_string(file).with_context(|| format!("cannot read --obstacles {}", file.display()))?;
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let body = line.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        let parsed = match fields.as_slice() {
            [x, y] => x.parse::<f64>().ok().zip(y.parse::<f64>().ok()).filter(|(x, y)| x.is_finite() && y.is_finite()),
            _ => None,
        };
        let point = parsed.with_context(|| format!("{}:{line_no}: expected two numbers `x y` in metres, got {body:?}", file.display()))?;
        points.push((line_no, point));
    }
    Ok(points)
}

/// An S × S m office floor at 1 cm: outer walls, a 10 m grid of 10 cm inner walls with 1.5 m doors
/// (placed differently per wall so the path must weave), and 0.3 m pillars.
fn generate_floor(side_m: f64) -> anyhow::Result<OccupancyGrid> {
    const RES: f64 = 0.01;
    if !(side_m.is_finite() && (5.0..=100.0).contains(&side_m)) {
        bail!("--generate-floor {side_m}: must be 5…100 m");
    }
    let n = (side_m / RES).round() as usize;
    let mut grid = OccupancyGrid::filled(n, n, RES, Pose2::new(0.0, 0.0, 0.0), FREE);
    let mut fill = |x0: f64, y0: f64, x1: f64, y1: f64| {
        let c = |v: f64| ((v / RES).round().max(0.0) as usize).min(n);
        for iy in c(y0)..c(y1) {
            let row = iy * n;
            grid.cells[row + c(x0)..row + c(x1)].fill(OCCUPIED);
        }
    };
    let wall = 0.1;
    fill(0.0, 0.0, side_m, wall);
    fill(0.0, side_m - wall, side_m, side_m);
    fill(0.0, 0.0, wall, side_m);
    fill(side_m - wall, 0.0, side_m, side_m);
    let room = 10.0;
    let rooms = (side_m / room).floor() as usize;
    let door = 1.5;
    for k in 1..rooms {
        let at = k as f64 * room;
        for j in 0..rooms {
            let (a, b) = (j as f64 * room, (j as f64 + 1.0) * room);
            // Doors alternate between the two ends of each wall segment.
            let d0 = if (j + k) % 2 == 0 { a + 1.0 } else { b - 1.0 - door };
            fill(at, a, at + wall, d0);
            fill(at, d0 + door, at + wall, b);
            let d1 = if (j + k) % 2 == 1 { a + 1.0 } else { b - 1.0 - door };
            fill(a, at, d1, at + wall);
            fill(d1 + door, at, b, at + wall);
        }
    }
    for i in 0..rooms {
        for j in 0..rooms {
            let (cx, cy) = ((i as f64 + 0.5) * room, (j as f64 + 0.5) * room);
            for (dx, dy) in [(-2.0, -2.0), (2.0, -2.0), (-2.0, 2.0), (2.0, 2.0)] {
                fill(cx + dx - 0.15, cy + dy - 0.15, cx + dx + 0.15, cy + dy + 0.15);
            }
        }
    }
    Ok(grid)
}

/// CPU time of this thread (s): unlike wall time it does not count waiting for a core while
/// other jobs share the machine.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant Linux provides.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// The 1-minute load average, to judge how much the wall times were shared with other jobs.
fn load_avg() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

/// VmHWM (peak resident set) of this process in MB, from /proc/self/status; None when unreadable.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
