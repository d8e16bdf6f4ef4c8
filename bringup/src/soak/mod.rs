//! `robot soak --runs N --seed S [--json]` (issue #17 "Variety"): N simulator runs of generated
//! scenarios ([`generate`]) one after another through `robot run`'s own launcher, a line per run
//! and a summary: successes, collisions with what, where and whose fault ([`classify`]),
//! timeouts, the worst final error. A failed run keeps its scenario file and its recording in
//! the output directory (`robot run <scenario>` and `perception replay <recording>` take them);
//! a passed run's files are removed.

mod classify;
mod generate;

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use crate::run::{run, RunArgs};
use classify::Collision;
use generate::{Generated, SoakMap};

/// Arguments of `robot soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Runs, one after another.
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// Seed of the scenario generator (same seed, same scenarios).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the runs and the summary as JSON (the run lines go to stderr).
    #[arg(long)]
    pub json: bool,
    /// Configuration directory of every run.
    #[arg(long, default_value = "configs/fast")]
    pub config_dir: PathBuf,
    /// Maps, alternated run by run: `name=map.yaml,…`.
    #[arg(long, default_value = "lab=maps/lab.yaml,depot=maps/nav2-depot.yaml")]
    pub maps: String,
    /// Where scenarios and recordings of failed runs are kept.
    #[arg(long, default_value = "soak")]
    pub out: PathBuf,
    /// Give up on a run after this long (s).
    #[arg(long, default_value_t = 150.0)]
    pub timeout: f64,
    /// Make only run K (from 1) of the seed's sequence: the same scenario, map and draws as in
    /// the full soak (a scenario's seed depends only on the soak's seed and the run's index), to
    /// repeat one failed run of a long soak (`--runs` is then ignored).
    #[arg(long, value_name = "K")]
    pub only: Option<usize>,
}

/// One run's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct SoakRun {
    /// From 1.
    pub run: usize,
    /// The scenario drawn.
    pub scenario: Generated,
    /// `robot run`'s verdict.
    pub success: bool,
    /// `done`, `timeout`, …
    pub outcome: String,
    /// Why not, in words.
    pub failure: Option<String>,
    /// |true − goal| at the end (m).
    pub final_position_error_m: f64,
    /// Heading error at the end (deg).
    pub final_heading_error_deg: f64,
    /// From start to the end (s).
    pub time_s: f64,
    /// Every contact, classified.
    pub collisions: Vec<Collision>,
    /// Files kept for replay (failed runs).
    pub kept: Vec<PathBuf>,
    /// Failed runs: how long the robot stood blocked, per reason (name, s, stops), longest first.
    pub stood: Vec<(String, f64, usize)>,
}

/// The soak's totals.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SoakSummary {
    /// Runs made.
    pub runs: usize,
    /// Runs `robot run` called a success.
    pub successes: usize,
    /// Runs that timed out.
    pub timeouts: usize,
    /// Contacts that were the robot's fault.
    pub robot_collisions: usize,
    /// Contacts that were not (an obstacle drove into it standing, or appeared on it).
    pub other_collisions: usize,
    /// Runs that failed for another reason.
    pub other_failures: usize,
    /// Of the failed runs: those that ended `done` within the tolerances, every contact not the
    /// robot's fault (a scripted disc drove through it standing, a box appeared on it).
    pub arrived_hit_by_others: usize,
    /// Largest final position error of the runs that ended `done` (m).
    pub worst_final_position_error_m: Option<f64>,
    /// Largest final heading error of those runs (deg).
    pub worst_final_heading_error_deg: Option<f64>,
    /// Successes per map.
    pub per_map: std::collections::BTreeMap<String, (usize, usize)>,
}

/// `robot run`'s tolerances for every soak run (its defaults: 2 cm, 1°).
const POSITION_TOLERANCE_M: f64 = 0.02;
/// Degrees.
const HEADING_TOLERANCE_DEG: f64 = 1.0;

fn parse_maps(text: &str) -> Result<Vec<SoakMap>> {
    let maps: Vec<SoakMap> = text
        .split(',')
        .map(|item| match item.split_once('=') {
            Some((name, yaml)) if !name.is_empty() && !yaml.is_empty() => Ok(SoakMap { name: name.to_string(), yaml: PathBuf::from(yaml) }),
            _ => bail!("--maps: `{item}` is not NAME=MAP.yaml"),
        })
        .collect::<Result<_>>()?;
    for m in &maps {
        if !m.yaml.is_file() {
            bail!("--maps: {} ({}) does not exist", m.yaml.display(), m.name);
        }
    }
    Ok(maps)
}

/// Runs the soak; the exit status is 0 when every run succeeded.
pub fn soak(args: &SoakArgs) -> Result<bool> {
    if args.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let maps = parse_maps(&args.maps)?;
    let indices: Vec<usize> = match args.only {
        Some(0) => bail!("--only counts runs from 1"),
        Some(k) => vec![k - 1],
        None => (0..args.runs).collect(),
    };
    let (robot, perception) = (args.config_dir.join("robot.toml"), args.config_dir.join("perception.toml"));
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut runs = Vec::new();
    for index in indices {
        let map = &maps[index % maps.len()];
        let generated = generate::generate(&args.out, index, args.seed, map, &robot, &perception)?;
        let recording = generated.path.with_extension("mcap");
        let run_args = RunArgs {
            perception_map: None,
            scenario: Some(generated.path.clone()),
            config_dir: Some(args.config_dir.clone()),
            position_tolerance: POSITION_TOLERANCE_M,
            heading_tolerance: HEADING_TOLERANCE_DEG,
            timeout: args.timeout,
            prefix: Some(format!("soak-{}-{}-{}", std::process::id(), args.seed, index + 1)),
            json: false,
            no_restart: false,
            record: Some(recording.clone()),
            foxglove: None,
            console: None,
            no_initial_pose: false,
        };
        let result = match run(run_args) {
            Ok(summary) => {
                let scenario = sim::scenario::Scenario::load(&generated.path)?;
                let collisions = if summary.collisions > 0 { classify::collisions(&recording, &scenario)? } else { Vec::new() };
                let stood = if summary.success { Vec::new() } else { classify::stood(&recording).unwrap_or_default() };
                let kept = if summary.success {
                    let _ = std::fs::remove_file(&recording);
                    let _ = std::fs::remove_file(&generated.path);
                    Vec::new()
                } else {
                    vec![generated.path.clone(), recording]
                };
                SoakRun {
                    run: index + 1,
                    scenario: generated,
                    success: summary.success,
                    outcome: summary.outcome.clone(),
                    failure: summary.failure.clone(),
                    final_position_error_m: summary.final_position_error_m,
                    final_heading_error_deg: summary.final_heading_error_deg,
                    time_s: summary.time_s,
                    collisions,
                    kept,
                    stood,
                }
            }
            // A run that ends in an error (no path ever published, a child that would not
            // start) is a failed run of the soak, kept for replay, not the end of the soak.
            Err(e) => SoakRun {
                run: index + 1,
                scenario: generated.clone(),
                success: false,
                outcome: "error".into(),
                failure: Some(format!("{e:#}")),
                final_position_error_m: f64::NAN,
                final_heading_error_deg: f64::NAN,
                time_s: f64::NAN,
                collisions: Vec::new(),
                kept: vec![generated.path.clone(), recording],
                stood: Vec::new(),
            },
        };
        let line = run_line(&result, args.only.unwrap_or(args.runs));
        if args.json {
            eprintln!("{line}");
        } else {
            println!("{line}");
        }
        runs.push(result);
        if shared_types::stop_signal::requested() {
            break;
        }
    }
    let summary = summarise(&runs);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "runs": runs, "summary": summary }))?);
    } else {
        print_summary(&summary, &runs);
    }
    Ok(summary.successes == summary.runs)
}

fn run_line(r: &SoakRun, total: usize) -> String {
    let g = &r.scenario;
    let what = format!(
        "{} ({:.2}, {:.2}, {:.2}) → ({:.2}, {:.2}, {:.2}); boxes {} + {} appearing, movers {}{}",
        g.map, g.start[0], g.start[1], g.start[2], g.goal[0], g.goal[1], g.goal[2], g.boxes_placed, g.boxes_appearing, g.movers,
        if g.faults.is_empty() { String::new() } else { format!(", faults: {}", g.faults.join(", ")) }
    );
    let verdict = if r.success {
        format!("SUCCESS {:.1} mm {:.2}° in {:.1} s", r.final_position_error_m * 1e3, r.final_heading_error_deg, r.time_s)
    } else {
        format!("FAILED ({}) after {:.1} s, kept {}", r.failure.as_deref().unwrap_or(&r.outcome), r.time_s, r.kept.first().map(|p| p.display().to_string()).unwrap_or_default())
    };
    let hits: Vec<String> = r.collisions.iter().map(|c| format!("; hit {} at ({:.2}, {:.2}) t={:.1} s: {}{}", c.with, c.at[0], c.at[1], c.t_s, c.why, if c.robot_fault { "" } else { " (not the robot's fault)" })).collect();
    let stood: Vec<String> = r.stood.iter().map(|(why, s, n)| format!("{why} {s:.1} s ({n}×)")).collect();
    let stood = if stood.is_empty() { String::new() } else { format!("; stood {}", stood.join(", ")) };
    format!("run {:>2}/{total} {what}: {verdict}{stood}{}", r.run, hits.concat())
}

fn summarise(runs: &[SoakRun]) -> SoakSummary {
    let mut s = SoakSummary { runs: runs.len(), ..SoakSummary::default() };
    for r in runs {
        let entry = s.per_map.entry(r.scenario.map.clone()).or_default();
        entry.1 += 1;
        if r.success {
            s.successes += 1;
            entry.0 += 1;
        } else if r.outcome == "timeout" {
            s.timeouts += 1;
        } else if r.collisions.is_empty() {
            s.other_failures += 1;
        }
        if !r.success && r.outcome == "done" && !r.collisions.is_empty() && r.collisions.iter().all(|c| !c.robot_fault) && r.final_position_error_m <= POSITION_TOLERANCE_M && r.final_heading_error_deg <= HEADING_TOLERANCE_DEG {
            s.arrived_hit_by_others += 1;
        }
        s.robot_collisions += r.collisions.iter().filter(|c| c.robot_fault).count();
        s.other_collisions += r.collisions.iter().filter(|c| !c.robot_fault).count();
        if r.outcome == "done" {
            let worse = |a: Option<f64>, b: f64| Some(a.map_or(b, |a| a.max(b)));
            s.worst_final_position_error_m = worse(s.worst_final_position_error_m, r.final_position_error_m);
            s.worst_final_heading_error_deg = worse(s.worst_final_heading_error_deg, r.final_heading_error_deg);
        }
    }
    s
}

fn print_summary(s: &SoakSummary, runs: &[SoakRun]) {
    println!("soak: {} of {} runs succeeded", s.successes, s.runs);
    for (map, (ok, n)) in &s.per_map {
        println!("  {map:<8} {ok} of {n}");
    }
    println!("  timeouts {}, other failures {}", s.timeouts, s.other_failures);
    println!("  collisions: {} the robot's fault, {} not; {} failed runs arrived but were hit by others only", s.robot_collisions, s.other_collisions, s.arrived_hit_by_others);
    for r in runs {
        for c in &r.collisions {
            println!("    run {}: {} at ({:.2}, {:.2}), t = {:.1} s: {}", r.run, c.with, c.at[0], c.at[1], c.t_s, c.why);
        }
    }
    let f = |v: Option<f64>, scale: f64, unit: &str| v.map(|v| format!("{:.1} {unit}", v * scale)).unwrap_or_else(|| "n/a".into());
    println!("  worst final error (runs that ended done): {} / {}", f(s.worst_final_position_error_m, 1e3, "mm"), f(s.worst_final_heading_error_deg, 1.0, "°"));
}
