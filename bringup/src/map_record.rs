//! `robot map record [SCENARIO] -o drive.mcap` (issue 12): the system in mapping mode, recorded,
//! while a person drives (`robot teleop` on the same `--prefix`). In the simulator the world is
//! the scenario's, which perception never sees (`perception run --mapping`, no `--map`); with
//! `--hardware` nothing is simulated: perception reads its configured lidar and rt-loop drives
//! its configured motor backend. Ends on Ctrl-C, after `--duration`, or when a process dies;
//! rt-loop stops first (neutral duties), the recording is closed last.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use shared_types::channels::{safety::flags, CommandKind};
use shared_types::config::{self, RobotConfig, RtLoopConfig};
use shared_types::geometry::wrap_angle;
use shared_types::{stop_signal, Pose2, Stamp};
use sim::scenario::Scenario;

use crate::binaries;
use crate::children::{describe, ChildProc};
use crate::link::{drain, latest, Link};
use crate::record;
use crate::setup::fresh_log_dir;

/// Arguments of `robot map record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Scenario (the simulated world and start pose; default: the thesis run's).
    scenario: Option<PathBuf>,
    /// The recording (MCAP) to write.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Config directory (the one rule: flag, `$ROBOT_CONFIG_DIR`, `./configs`, `/etc/robot`).
    #[arg(long)]
    config_dir: Option<PathBuf>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// On the robot: real lidar and motors, no simulator (the scenario is not used).
    #[arg(long, conflicts_with = "scenario")]
    hardware: bool,
}

fn os(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<OsString> {
    args.iter().map(|a| a.as_ref().to_os_string()).collect()
}

/// Runs `robot map record`; `prefix` is the global `--prefix` (default `map-<pid>`).
pub fn record_command(prefix: &str, args: &RecordArgs) -> Result<()> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration must be > 0 s, got {d}");
        }
    }
    stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    let dir = config::config_dir(args.config_dir.as_deref())?;
    let (robot, rt_loop, perception) = (dir.join("robot.toml"), dir.join("rt-loop.toml"), dir.join("perception.toml"));
    // Every file checked before anything starts.
    let robot_cfg: RobotConfig = config::load(&robot).context("bad robot config")?;
    let rt_cfg: RtLoopConfig = config::load(&rt_loop).context("bad rt-loop config")?;
    rt_cfg.check_against_robot(&robot_cfg).map_err(|reason| anyhow::anyhow!("{}: {reason}", rt_loop.display()))?;
    // Mapping mode needs no map: `[map] yaml` may name a file a new room does not have yet.
    let _: shared_types::config::PerceptionConfig = config::load_ignoring(&perception, &["map.yaml"]).context("bad perception config")?;
    let scenario = if args.hardware {
        None
    } else {
        let path = match &args.scenario {
            Some(p) => p.clone(),
            None => [dir.join("scenarios/thesis_a_to_b.toml"), dir.join("../scenarios/thesis_a_to_b.toml")]
                .into_iter()
                .find(|p| p.is_file())
                .context("no scenario given and no scenarios/thesis_a_to_b.toml in or beside the config directory")?,
        };
        let s = Scenario::load(&path).map_err(anyhow::Error::new).context("bad scenario")?;
        Some((path, s))
    };
    binaries::build_if_under_cargo()?;
    let prefix = if prefix.is_empty() { format!("map-{}", std::process::id()) } else { prefix.to_string() };
    let log_dir = fresh_log_dir(&prefix)?;
    // The three configs attached and the laser mount as `robot run` records them, but no map:
    // mapping mode has none (`RecordOptions::from_config_files` would want `[map] yaml`).
    let mut options = record::RecordOptions { base_from_laser: Some(robot_cfg.laser.base_from_laser()), ..record::RecordOptions::default() };
    for file in [&robot, &rt_loop, &perception] {
        let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        options.attachments.push((format!("configs/{name}"), file.clone()));
    }
    if let Some((path, _)) = &scenario {
        options.attachments.push(("scenario.toml".into(), path.clone()));
    }
    let recorder = record::start(&prefix, &args.output, options)?;

    let mut children: Vec<ChildProc> = Vec::new();
    let result = launch_and_wait(&prefix, args, &dir, &scenario, &log_dir, &mut children);
    // rt-loop (last started) first: neutral duties before anything else goes.
    for child in children.iter_mut().rev() {
        child.terminate(Duration::from_secs(3));
    }
    let stats = recorder.stop()?;
    eprintln!("robot: recorded {} messages in {:.1} s to {} (logs in {})", stats.messages, stats.duration_s, stats.path.display(), log_dir.display());
    result
}

fn launch_and_wait(prefix: &str, args: &RecordArgs, dir: &Path, scenario: &Option<(PathBuf, Scenario)>, log_dir: &Path, children: &mut Vec<ChildProc>) -> Result<()> {
    let (robot, rt_loop, perception) = (dir.join("robot.toml"), dir.join("rt-loop.toml"), dir.join("perception.toml"));
    let mut perception_args = os(&[&"run", &"--mapping", &"--config", &perception, &"--robot", &robot, &"--prefix", &prefix]);
    let mut rt_args = os(&[&"--config", &rt_loop, &"--robot", &robot, &"--prefix", &prefix]);
    let mut start = Pose2::default();
    if let Some((path, s)) = scenario {
        let lidar_link = log_dir.join("lidar");
        let sim_args = os(&[&"--scenario", path, &"--robot", &robot, &"--prefix", &prefix, &"--lidar-link", &lidar_link]);
        children.push(ChildProc::spawn("sim", &binaries::sibling("sim")?, sim_args, log_dir)?);
        let ready = children[0].wait_ready("sim: ready", Duration::from_secs(30))?;
        let lidar = ready.split_whitespace().find_map(|w| w.strip_prefix("lidar=")).context("sim's ready line names no lidar device")?.to_string();
        perception_args.extend(os(&[&"--device", &lidar]));
        rt_args.extend(os(&[&"--motor", &"sim"]));
        start = s.start();
    }
    children.push(ChildProc::spawn("perception", &binaries::sibling("perception")?, perception_args, log_dir)?);
    children.last_mut().context("no child")?.wait_ready("perception: ready", Duration::from_secs(30))?;
    children.push(ChildProc::spawn("rt-loop", &binaries::sibling("rt-loop")?, rt_args, log_dir)?);
    children.last_mut().context("no child")?.wait_ready("rt-loop: ready", Duration::from_secs(30))?;
    // The map frame is the start pose (the scenario's, or the origin on the robot).
    let mut link = Link::open(prefix)?;
    link.send(CommandKind::SetInitialPose, start)?;
    wait_mapping_at(&link, start, children)?;
    println!("robot map record: mapping on prefix `{prefix}`, recording to {}; drive with `robot --prefix {prefix} teleop`, Ctrl-C ends", args.output.display());
    let started = Instant::now();
    while !stop_signal::requested() {
        if args.duration.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
            return Ok(());
        }
        for child in children.iter_mut() {
            if let Some(status) = child.exited() {
                bail!("{} died ({}); the recording so far is kept\n{}", child.name, describe(status), child.log_tail());
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

/// Waits until rt-loop carries the initial pose `start` and perception has matched a scan taken
/// after that, so a drive begun on the "mapping" line never starts from the model pose of before
/// (issue 12: scans stamped in between went into the recording at the origin, 1.1 m off).
fn wait_mapping_at(link: &Link, start: Pose2, children: &mut [ChildProc]) -> Result<()> {
    const WAIT: Duration = Duration::from_secs(20);
    let began = Instant::now();
    let mut applied: Option<Stamp> = None;
    loop {
        if applied.is_none() {
            if let Some(s) = latest(&link.status)? {
                // At rest rt-loop sets the model exactly; 1 mm / 1 mrad is float noise.
                if s.pose_in_map.distance_to(&start) <= 1e-3 && wrap_angle(s.pose_in_map.theta - start.theta).abs() <= 1e-3 {
                    applied = Some(s.stamp);
                }
            }
        }
        if let Some(t) = applied {
            let mut matched = false;
            drain(&link.safety, |h| matched |= h.scan_stamp > t && h.flags & flags::LOCALIZED != 0)?;
            if matched {
                return Ok(());
            }
        }
        for child in children.iter_mut() {
            if let Some(status) = child.exited() {
                bail!("{} died ({}) before mapping began\n{}", child.name, describe(status), child.log_tail());
            }
        }
        if began.elapsed() > WAIT {
            match applied {
                None => bail!("rt-loop did not take the initial pose {start:?} within {} s (robot/status)", WAIT.as_secs()),
                Some(_) => {
                    tracing::warn!("perception matched no scan within {} s of the initial pose; recording anyway (is the lidar seeing anything?)", WAIT.as_secs());
                    return Ok(());
                }
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
