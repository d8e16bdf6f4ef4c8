//! `robot run <scenario>`: start sim, perception and rt-loop, drive the scenario's mission,
//! supervise, and summarise. Exits 0 only when rt-loop reports done, the true pose (sim/truth)
//! is within the tolerances of the goal, and nothing collided.

use std::ffi::OsString;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use shared_types::channels::CommandKind;
use shared_types::geometry::wrap_angle;
use shared_types::{stop_signal, Pose2, RunState};

use crate::binaries;
use crate::record;
use crate::children::{describe, ChildProc};
use crate::link::Link;
use crate::monitor::Seen;
use shared_types::stats::percentile;
use crate::setup::{fresh_log_dir, reason_name, resolve_paths, Paths};
use crate::summary::Summary;

/// Arguments of `robot run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (default: the thesis run A → B).
    pub scenario: Option<PathBuf>,
    /// Directory with `robot.toml`, `rt-loop.toml`, `perception.toml`; its robot.toml is also
    /// the simulated robot. Default: `$ROBOT_CONFIG_DIR`, else `./configs` (the thesis's own
    /// limits, a run of about 7½ minutes), else `/etc/robot`; `configs/fast` has the thesis
    /// limits ×10 (about 90 s). Given twice, the last wins.
    #[arg(long, overrides_with = "config_dir")]
    pub config_dir: Option<PathBuf>,
    /// Success needs the true pose (sim/truth) this close to the goal (m; thesis: 2 cells).
    #[arg(long, default_value_t = 0.02)]
    pub position_tolerance: f64,
    /// … and its heading this close to the goal's (degrees; thesis: 1°).
    #[arg(long, default_value_t = 1.0)]
    pub heading_tolerance: f64,
    /// Give up after this long (s), counted from the launch: the wait for the first path and
    /// the drive share it.
    #[arg(long, default_value_t = 1800.0)]
    pub timeout: f64,
    /// Run prefix of every channel name (default: `run-<pid>-<6 random hex digits>`); refused
    /// when a running system already uses it.
    #[arg(long)]
    pub prefix: Option<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Do not send the scenario's start pose: perception localises globally from its scans
    /// (issue 13) before the goal is planned.
    #[arg(long)]
    pub no_initial_pose: bool,
    /// Perception localises and plans on this map (YAML) instead of the scenario's, while the
    /// simulator's world stays the scenario's: a coarse copy of the room or a map built by
    /// `robot map build` (issues 12, 18).
    #[arg(long, value_name = "YAML")]
    pub perception_map: Option<PathBuf>,
    /// Do not restart perception when it dies.
    #[arg(long)]
    pub no_restart: bool,
    /// Record every channel to this MCAP file (see `robot record`).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Serve the run live to Foxglove (see `robot foxglove`), on 127.0.0.1:8765 or `--foxglove=ADDR`.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = crate::foxglove::DEFAULT_LISTEN, value_name = "ADDR")]
    pub foxglove: Option<std::net::SocketAddr>,
    /// Serve the operator console beside the run: `--console` (127.0.0.1:8080) or `--console=ADDR` (see `robot console`).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true, default_missing_value = "127.0.0.1:8080")]
    pub console: Option<std::net::SocketAddr>,
}

fn os(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<OsString> {
    args.iter().map(|a| a.as_ref().to_os_string()).collect()
}

fn wait_for_plan(link: &Link, seen: &mut Seen, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    let mut said: Option<Option<String>> = None;
    while seen.plan_ids.is_empty() {
        seen.poll(link)?;
        if stop_signal::requested() {
            bail!("interrupted while waiting for a path");
        }
        if seen.no_path_now && said.as_ref() != Some(&seen.no_path_why) {
            eprintln!("robot: perception reports no path to the goal ({}); waiting for the way to open", seen.no_path_why.as_deref().unwrap_or("no reason given"));
            said = Some(seen.no_path_why.clone());
        }
        if Instant::now() > deadline {
            let why = match (seen.no_path_now, &seen.no_path_why) {
                (true, Some(why)) => format!(" (it reports no path to the goal: {why})"),
                (true, None) => " (it reports no path to the goal)".to_string(),
                _ => String::new(),
            };
            bail!("perception published no path within {:.0} s{why}", timeout.as_secs_f64());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// The run's prefix: `--prefix`, else a fresh default. An empty one counts as none: clap fills
/// the field from the global `--prefix` (default ""), and "" is the bare service names every
/// `robot run` used to share, so two runs drove each other's robot.
pub fn run_prefix(args: &RunArgs) -> String {
    args.prefix.clone().filter(|p| !p.trim_matches('/').is_empty()).unwrap_or_else(crate::prefix::default_prefix)
}

/// Runs the scenario; returns the summary (also printed).
pub fn run(args: RunArgs) -> Result<Summary> {
    stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    if let Some(listen) = args.foxglove {
        crate::foxglove::check_listen(listen)?;
    }
    let (paths, scenario) = resolve_paths(&args)?;
    let prefix = run_prefix(&args);
    // Before anything subscribes or starts: a second system under a prefix in use would drive
    // the first one's robot (prefix.rs).
    crate::prefix::ensure_free(&prefix)?;
    binaries::build_if_under_cargo()?;
    let log_dir = fresh_log_dir(&prefix)?;
    let goal = scenario.file.goal.pose();
    let start = scenario.start();
    // The recorder subscribes before anything publishes, so the recording starts with the run.
    let recorder = match &args.record {
        Some(file) => {
            let mut options = record::RecordOptions::from_config_files(&paths.robot, &paths.rt_loop, &paths.perception)?;
            options.attachments.push(("scenario.toml".into(), paths.scenario.clone()));
            options.set_map(&paths.map);
            Some(record::start(&prefix, file, options)?)
        }
        None => None,
    };
    // Like the recorder: subscribed before anything publishes; stops when run() returns.
    let _live = match args.foxglove {
        Some(listen) => {
            let options = record::RecordOptions::from_config_files(&paths.robot, &paths.rt_loop, &paths.perception)?;
            let live = crate::foxglove::start(&prefix, crate::foxglove::LiveOptions::new(listen, options))?;
            eprintln!("robot: Foxglove live on ws://{}:{}", listen.ip(), live.port());
            Some(live)
        }
        None => None,
    };

    let _console = match args.console {
        Some(listen) => Some(crate::console::start(&prefix, &crate::console::ConsoleArgs { listen, token_file: None, config_dir: paths.robot.parent().map(Path::to_path_buf), beside_run: true })?),
        None => None,
    };
    // The plant must be the robot the controllers are configured for; the pty link is the run's
    // own so that parallel runs never share a lidar.
    // One deadline for the whole run: waiting for a path and driving used to have one each, so
    // a run on a poor map could take twice `--timeout`.
    let run_deadline = Instant::now() + Duration::from_secs_f64(args.timeout);
    let lidar_link = log_dir.join("lidar");
    let sim_args = os(&[&"--scenario", &paths.scenario, &"--robot", &paths.robot, &"--prefix", &prefix, &"--lidar-link", &lidar_link]);
    let mut sim = ChildProc::spawn("sim", &binaries::sibling("sim")?, sim_args, &log_dir)?;
    let ready = sim.wait_ready("sim: ready", Duration::from_secs(30))?;
    let lidar = ready.split_whitespace().find_map(|w| w.strip_prefix("lidar=")).context("sim's ready line names no lidar device")?.to_string();
    let mut perception = ChildProc::spawn(
        "perception",
        &binaries::sibling("perception")?,
        os(&[&"run", &"--config", &paths.perception, &"--robot", &paths.robot, &"--map", &paths.map, &"--prefix", &prefix, &"--device", &lidar]),
        &log_dir,
    )?;
    perception.wait_ready("perception: ready", Duration::from_secs(30))?;
    // rt-loop's own latency figures (stop → neutral) for the summary, written when it exits.
    let rt_timing = log_dir.join("rt-loop-timing.json");
    let mut rt = ChildProc::spawn(
        "rt-loop",
        &binaries::sibling("rt-loop")?,
        os(&[&"--config", &paths.rt_loop, &"--robot", &paths.robot, &"--prefix", &prefix, &"--motor", &"sim", &"--timing-summary", &rt_timing]),
        &log_dir,
    )?;
    rt.wait_ready("rt-loop: ready", Duration::from_secs(30))?;

    let mut link = Link::open(&prefix)?;
    let mut seen = Seen::new(&scenario);
    // The operator's approximate initial pose and the goal (thesis §8: ControlDesk inputs);
    // without the pose, perception's global localisation finds it (issue 13).
    if !args.no_initial_pose {
        link.send(CommandKind::SetInitialPose, start)?;
    }
    link.send(CommandKind::SetGoal, goal)?;
    wait_for_plan(&link, &mut seen, run_deadline.saturating_duration_since(Instant::now()))?;
    // Start needs the plan loaded in rt-loop, not just published.
    let deadline = Instant::now() + Duration::from_secs(5);
    while seen.status.is_none_or(|s| s.plan_id == 0) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
        seen.poll(&link)?;
    }
    link.send(CommandKind::Start, goal)?;
    let started = Instant::now();
    seen.start_stamp = shared_types::Stamp::now();
    let tty = std::io::stderr().is_terminal();
    let mut last_progress = Instant::now();
    let mut restarts = 0u32;
    let mut fault_since: Option<Instant> = None;
    let mut resumes: Vec<String> = Vec::new();
    // The launcher's own stop (perception died) is resumed like a fault; an operator's stands.
    let mut our_stop = false;
    let outcome = loop {
        std::thread::sleep(Duration::from_millis(20));
        seen.poll(&link)?;
        if stop_signal::requested() {
            break "interrupted".to_string();
        }
        if let Some(status) = rt.exited() {
            break format!("child died: rt-loop ({})", describe(status));
        }
        if let Some(status) = sim.exited() {
            break format!("child died: sim ({})", describe(status));
        }
        if let Some(status) = perception.exited() {
            // Stop first: rt-loop goes neutral within a cycle, long before its own heartbeat
            // timeout would fault it.
            link.send(CommandKind::Stop, goal)?;
            our_stop = true;
            eprintln!("\nrobot: perception died ({}){}", describe(status), if args.no_restart { "" } else { "; restarting it" });
            if args.no_restart {
                break format!("child died: perception ({})", describe(status));
            }
            restarts += 1;
            perception.respawn(&log_dir)?;
            perception.wait_ready("perception: ready", Duration::from_secs(30))?;
            // The new perception learns where the robot is from rt-loop's model and the goal
            // from us; the fault handling below resumes the run once it has localised.
            let model = seen.status.map(|s| s.pose_in_map).unwrap_or(start);
            link.send(CommandKind::SetInitialPose, model)?;
            link.send(CommandKind::SetGoal, goal)?;
            link.send(CommandKind::Reset, goal)?;
        }
        match seen.state() {
            Some(RunState::Done) => break "done".to_string(),
            // An operator's stop (from the console or `robot stop`) stands until the operator starts again.
            Some(state @ (RunState::Fault | RunState::Waiting))
                if seen.plan_ids.last().is_some() && (our_stop || seen.status.is_none_or(|s| s.reason != shared_types::channels::status::reason::OPERATOR_STOP)) =>
            {
                // rt-loop stopped (lost heartbeat or pose fixes, or our stop): resume as the
                // operator would once perception is back and localised again.
                let since = *fault_since.get_or_insert_with(Instant::now);
                if since.elapsed() > Duration::from_secs(60) {
                    break format!("{} for 60 s (reason {})", state.name(), reason_name(seen.status.map_or(0, |s| s.reason)));
                }
                if since.elapsed() > Duration::from_millis(500) && seen.perception_healthy() {
                    if state == RunState::Fault {
                        link.send(CommandKind::Reset, goal)?;
                    }
                    link.send(CommandKind::Start, goal)?;
                    let why = format!("{} ({})", state.name(), reason_name(seen.status.map_or(0, |s| s.reason)));
                    eprintln!("\nrobot: rt-loop was in {why}; perception is localised again: resumed");
                    resumes.push(why);
                    fault_since = None;
                    our_stop = false;
                }
            }
            _ => fault_since = None,
        }
        if Instant::now() > run_deadline {
            break "timeout".to_string();
        }
        if last_progress.elapsed() > Duration::from_millis(if tty { 200 } else { 5000 }) {
            last_progress = Instant::now();
            progress(&seen, goal, started, tty);
        }
    };
    // The run ends as an operator ends one: a stop command (so every run measures stop →
    // neutral, issue #17), then rt-loop first: it writes neutral duties before it exits; then the rest.
    if rt.exited().is_none() {
        link.send(CommandKind::Stop, goal)?;
        std::thread::sleep(Duration::from_millis(50));
    }
    rt.terminate(Duration::from_secs(3));
    perception.terminate(Duration::from_secs(3));
    std::thread::sleep(Duration::from_millis(100));
    seen.poll(&link)?;
    sim.terminate(Duration::from_secs(3));
    if let Some(recorder) = recorder {
        let stats = recorder.stop()?;
        eprintln!("robot: recorded {} messages in {:.1} s to {}", stats.messages, stats.duration_s, stats.path.display());
    }
    if tty {
        eprintln!();
    }
    let tolerance = (args.position_tolerance, args.heading_tolerance);
    let mut summary = summarise(&paths, outcome, &seen, goal, tolerance, started, restarts, resumes, &log_dir);
    crate::summary::RtTiming::fill(crate::summary::RtTiming::read(&rt_timing), &mut summary);
    Ok(summary)
}

fn progress(seen: &Seen, goal: Pose2, started: Instant, tty: bool) {
    let state = seen.state().map(RunState::name).unwrap_or("?");
    let (dist, v) = seen.truth.map(|t| (t.pose_in_map.distance_to(&goal), t.v)).unwrap_or((f64::NAN, 0.0));
    let line = format!(
        "t={:6.1}s state={state:<10} to-goal={dist:5.2} m v={v:5.3} m/s replans={}{}{}",
        started.elapsed().as_secs_f64(),
        seen.plan_ids.len().saturating_sub(1),
        if seen.dead_reckoning_m > 0.0 || seen.status.is_some_and(|s| s.flags & shared_types::channels::status::status_flags::DEAD_RECKONING != 0) {
            format!(" DEAD RECKONING {:.2} m", seen.dead_reckoning_m)
        } else {
            String::new()
        },
        match (seen.no_path_now, &seen.no_path_why) {
            (true, Some(why)) => format!(" NO PATH: {why}"),
            (true, None) => " NO PATH".to_string(),
            _ => String::new(),
        }
    );
    let mut err = std::io::stderr();
    let _ = if tty { write!(err, "\r{line}\x1b[K") } else { writeln!(err, "{line}") };
    let _ = err.flush();
}

#[allow(clippy::too_many_arguments)]
fn summarise(paths: &Paths, outcome: String, seen: &Seen, goal: Pose2, (tol_m, tol_deg): (f64, f64), started: Instant, restarts: u32, resumes: Vec<String>, log_dir: &Path) -> Summary {
    let truth = seen.truth.unwrap_or_default();
    let status = seen.status.unwrap_or_default();
    let final_position_error_m = truth.pose_in_map.distance_to(&goal);
    let final_heading_error_deg = wrap_angle(truth.pose_in_map.theta - goal.theta).abs().to_degrees();
    // rt-loop's "done" is its model's opinion; the verdict is the simulator's true pose.
    let failure = if outcome != "done" {
        Some(format!("the run ended with `{outcome}`, not done"))
    } else if seen.truth.is_none() {
        Some("no sim/truth was seen, so the true pose is unknown".to_string())
    } else if truth.collisions > 0 {
        Some(format!("{} collision(s)", truth.collisions))
    } else if !(final_position_error_m <= tol_m && final_heading_error_deg <= tol_deg) {
        Some(format!(
            "rt-loop reports done, but the true pose is {:.1} mm / {:.2}° from the goal (tolerance {:.1} mm / {:.2}°)",
            final_position_error_m * 1e3,
            final_heading_error_deg,
            tol_m * 1e3,
            tol_deg
        ))
    } else {
        None
    };
    Summary {
        scenario: paths.scenario.display().to_string(),
        map: paths.map.display().to_string(),
        success: failure.is_none(),
        failure,
        outcome,
        time_s: started.elapsed().as_secs_f64(),
        planned_path_length_m: seen.first_plan_length_m,
        driven_distance_m: seen.driven_m,
        final_position_error_m,
        final_heading_error_deg,
        position_tolerance_m: tol_m,
        heading_tolerance_deg: tol_deg,
        min_clearance_m: truth.min_clearance_m,
        min_center_clearance_m: seen.min_center_clearance_m,
        collisions: truth.collisions,
        last_collision: (truth.collisions > 0).then(|| {
            let at = truth.last_collision_pose;
            [truth.last_collision_stamp.secs_since(seen.start_stamp), at.x, at.y]
        }),
        replans: seen.plan_ids.len().saturating_sub(1) as u64,
        stops: status.stops,
        too_close_stops: seen.too_close_stops,
        no_path_stops: seen.no_path_stops,
        blind_stops: seen.blind_stops,
        lost: seen.lost_stops,
        relocalisations: seen.relocalisations,
        dead_reckoning_episodes: seen.dead_reckoning_episodes,
        dead_reckoning_m_max: seen.dead_reckoning_m_max,
        no_path_reason: seen.no_path_why.clone().filter(|_| seen.no_path_now),
        faults: seen.faults.len() as u32,
        fault_reasons: seen.faults.clone(),
        loop_overruns: status.overruns,
        loop_cycles: status.cycles,
        pose_fixes: status.pose_fixes_applied,
        no_path_scans: seen.no_path_scans,
        scan_to_pose_fix_p50_ms: percentile(&seen.scan_to_fix_ms, 0.5),
        scan_to_pose_fix_p99_ms: percentile(&seen.scan_to_fix_ms, 0.99),
        pose_fix_to_applied_p50_ms: percentile(&seen.fix_to_applied_ms, 0.5),
        pose_fix_to_applied_p99_ms: percentile(&seen.fix_to_applied_ms, 0.99),
        stop_commands: None,
        stop_to_neutral_p50_ms: None,
        stop_to_neutral_p99_ms: None,
        stops_late: None,
        pose_fixes_late: None,
        perception_restarts: restarts,
        resumes: resumes.len() as u32,
        resume_reasons: resumes,
        log_dir: log_dir.display().to_string(),
    }
}
