//! What `robot run` checks and prepares before anything starts: the files (config directory by
//! the one rule, the scenario and its map) and the run's own log directory. A bad file moves
//! nothing (issue: bring-up, test 7).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use shared_types::channels::status::reason;
use shared_types::config::{self, PerceptionConfig, RobotConfig, RtLoopConfig};
use sim::scenario::Scenario;

use crate::run::RunArgs;

/// The files of one run, all checked before anything starts.
pub struct Paths {
    /// The scenario file.
    pub scenario: PathBuf,
    /// `robot.toml` (also the simulated robot).
    pub robot: PathBuf,
    /// `rt-loop.toml`.
    pub rt_loop: PathBuf,
    /// `perception.toml`.
    pub perception: PathBuf,
    /// Perception's map (`perception run --map`): the scenario's, or `--perception-map`.
    pub map: PathBuf,
}

/// The scenario to run: the given one, else `scenarios/thesis_a_to_b.toml` in the config
/// directory or beside it (a variant directory such as `configs/fast/` has none of its own).
fn default_scenario(dir: &Path) -> Result<PathBuf> {
    let name = Path::new("scenarios/thesis_a_to_b.toml");
    let candidates = [dir.join(name), dir.join("..").join(name)];
    match candidates.iter().find(|c| c.is_file()) {
        Some(found) => Ok(found.clone()),
        None => bail!("no scenario given and none at {} or {}", candidates[0].display(), candidates[1].display()),
    }
}

pub fn resolve_paths(args: &RunArgs) -> Result<(Paths, Scenario)> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout must be > 0 s, got {}", args.timeout);
    }
    if !(args.position_tolerance.is_finite() && args.position_tolerance > 0.0) {
        bail!("--position-tolerance must be > 0 m, got {}", args.position_tolerance);
    }
    if !(args.heading_tolerance.is_finite() && args.heading_tolerance > 0.0) {
        bail!("--heading-tolerance must be > 0 degrees, got {}", args.heading_tolerance);
    }
    // Everything is checked before anything starts: a bad file moves nothing (issue: bring-up, test 7).
    let scenario_path = match &args.scenario {
        Some(path) => path.clone(),
        None => default_scenario(&config::config_dir(args.config_dir.as_deref())?)?,
    };
    let scenario = Scenario::load(&scenario_path).map_err(anyhow::Error::new).context("bad scenario")?;
    let dir = config::config_dir(args.config_dir.as_deref())?;
    let map = match &args.perception_map {
        Some(map) => {
            // Loaded here so a bad map moves nothing; the simulator keeps the scenario's world.
            shared_types::map::load_map(map).map_err(anyhow::Error::new).with_context(|| format!("bad --perception-map {}", map.display()))?;
            map.clone()
        }
        None => config::resolve(scenario_path.parent().unwrap_or(Path::new(".")), &scenario.file.map),
    };
    let paths = Paths { scenario: scenario_path, robot: dir.join("robot.toml"), rt_loop: dir.join("rt-loop.toml"), perception: dir.join("perception.toml"), map };
    let robot_cfg: RobotConfig = config::load(&paths.robot).context("bad robot config")?;
    let rt_cfg: RtLoopConfig = config::load(&paths.rt_loop).context("bad rt-loop config")?;
    rt_cfg.check_against_robot(&robot_cfg).map_err(|reason| anyhow::anyhow!("{}: {reason}", paths.rt_loop.display()))?;
    let perception_cfg: PerceptionConfig = config::load(&paths.perception).context("bad perception config")?;
    // The scenario's world is what the lidar sees: perception must match scans against that map,
    // not whatever perception.toml names (a scenario on another map never localised).
    let configured = perception_cfg.map_yaml(paths.perception.parent().unwrap_or(Path::new(".")));
    if !same_file(&configured, &paths.map) {
        tracing::info!("perception runs on the scenario's map {} instead of {}'s {}", paths.map.display(), paths.perception.display(), configured.display());
    }
    Ok((paths, scenario))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// A fresh log directory for this run: `robot-<prefix>` in the temp dir, or `robot-<prefix>.N`
/// when an earlier run left one (logs of two runs are never mixed).
pub fn fresh_log_dir(prefix: &str) -> Result<PathBuf> {
    let base = std::env::temp_dir();
    for n in 0..10_000u32 {
        let dir = if n == 0 { base.join(format!("robot-{prefix}")) } else { base.join(format!("robot-{prefix}.{n}")) };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
        }
    }
    bail!("no free log directory name robot-{prefix}.N in {}", base.display())
}

/// The status reason code as a word (`shared_types::channels::status::reason::name`).
pub fn reason_name(code: u32) -> &'static str {
    reason::name(code)
}

