//! `perception run`: the perception process. One composition file (style.md): the lidar driver on
//! its own thread, the per-scan [`Pipeline`] on the main thread, iceoryx2 at the edges.
//!
//! Publishes `robot/safety` every scan (the heartbeat; also every 50 ms while the lidar is down,
//! with `LIDAR_OK` cleared), `robot/pose_fix` per accepted match, `robot/path` per plan and
//! `robot/scan` per scan. Reads `robot/odometry` (the ICP guess: the last fix moved by the
//! model's motion to the scan's stamp), `robot/command` (goal, initial pose) and `robot/status`
//! (the robot's path index).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use perception::lidar::{LidarDriver, LidarScan, LidarState};
use perception::localize::ScanGeometry;
use perception::odom_history::OdomHistory;
use perception::pipeline::{Pipeline, ScanInput};
use shared_types::channel::open;
use shared_types::channels::{safety::flags, Command, CommandKind, Odometry, PoseFix, ScanRecord, Status};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::load_map;
use shared_types::{stop_signal, Pose2, Stamp};

#[path = "run_global.rs"]
mod run_global;
use perception::global::{GlobalLocalizer, GlobalParams};
use perception::localize::LocalizeParams;
use perception::relocalise::{Decision, Mode, Recovery, RecoveryParams, Relocaliser, Tracked};
use run_global::{unposed, Global};

/// Arguments of `perception run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory of `perception.toml` and `robot.toml` (default: `$ROBOT_CONFIG_DIR`, else
    /// `./configs`, else `/etc/robot`).
    #[arg(long)]
    pub config_dir: Option<PathBuf>,
    /// perception.toml (default: in the config directory).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// robot.toml: footprint, laser mount, track (default: in the config directory).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// map_server YAML to localise and plan on; overrides `[map] yaml` of perception.toml
    /// (`robot run` passes its scenario's map).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Run prefix of the channel names.
    #[arg(long, default_value = "")]
    pub prefix: String,
    /// Serial device; overrides `[lidar] device`.
    #[arg(long)]
    pub device: Option<PathBuf>,
    /// Mapping mode (issue 12): no map, no planning; scans, too-close verdicts and the heartbeat
    /// (flag `MAPPING`) and pose fixes from local scan matching (`perception::mapping`).
    #[arg(long, conflicts_with = "map")]
    pub mapping: bool,
}

#[path = "run_mapping.rs"]
mod mapping;

#[path = "run_outputs.rs"]
mod outputs;
use outputs::{fill_record, publish_safety, Outputs};

/// Model poses older than this are forgotten; rt-loop's own ring is ≥ 2 s (design.md).
const HISTORY_S: f64 = 5.0;
/// No odometry for this long: rt-loop is not running (it publishes every 1 ms cycle).
const RT_LOOP_SILENT: Duration = Duration::from_millis(500);
/// A scan later than the newest model pose by more than this gets no model guess.
const MAX_EXTRAPOLATION_S: f64 = 0.25;
/// Heartbeat period while no scans arrive.
const HEARTBEAT_S: f64 = 0.05;

/// What the lidar thread tells the main thread.
enum LidarEvent {
    Scan(Box<LidarScan>),
    State(LidarState),
}

fn spawn_lidar(mut driver: LidarDriver, stop: Arc<AtomicBool>) -> Result<std::sync::mpsc::Receiver<LidarEvent>> {
    // Two scans of slack: if the pipeline falls behind, fresh scans are dropped rather than queued
    // (a late scan is worth less than the next one).
    let (tx, rx) = sync_channel(2);
    std::thread::Builder::new().name("lidar".into()).spawn(move || {
        let mut state = driver.state();
        while !stop.load(Ordering::SeqCst) && !stop_signal::requested() {
            let scan = driver.poll(Duration::from_millis(50)).map(|s| Box::new(s.clone()));
            if driver.state() != state {
                state = driver.state();
                if let Some(e) = driver.last_error() {
                    tracing::warn!("{driver:?}: {e}");
                }
                if tx.send(LidarEvent::State(state)).is_err() {
                    break;
                }
            }
            if let Some(scan) = scan {
                match tx.try_send(LidarEvent::Scan(scan)) {
                    Ok(()) | Err(TrySendError::Full(_)) => {}
                    Err(TrySendError::Disconnected(_)) => break,
                }
            }
        }
    })?;
    Ok(rx)
}

/// Runs the process until SIGINT/SIGTERM.
pub fn run(args: Args) -> Result<()> {
    let config_path = config::config_file(args.config.as_deref(), args.config_dir.as_deref(), "perception.toml")?;
    let robot_path = config::config_file(args.robot.as_deref(), args.config_dir.as_deref(), "robot.toml")?;
    let robot: RobotConfig = config::load(&robot_path)?;
    if args.mapping {
        // A new room has no map yet: `[map] yaml` need not exist (issue 12).
        let config: PerceptionConfig = config::load_ignoring(&config_path, &["map.yaml"])?;
        pin_threads(&config.threads.cores, "threads.cores");
        return mapping::run(&args, &config, &robot);
    }
    let config: PerceptionConfig = config::load(&config_path)?;
    let base_dir = config_path.parent().unwrap_or(std::path::Path::new("."));
    let map_yaml = args.map.clone().unwrap_or_else(|| config.map_yaml(base_dir));
    let (_, grid) = load_map(&map_yaml)?;
    tracing::info!("map {}", map_yaml.display());
    let mut pipeline = Pipeline::new(&grid, &config, &robot).context("cannot set up the scan pipeline")?;
    // Global localisation (issue 13) on a thread of its own; a map it cannot search on (no
    // walls) leaves only the operator's pose, and says why once.
    // The search thread starts on `search_cores`, then this thread (and the lidar driver it
    // starts) moves to `cores` (issue 17): each inherits the mask in force when it starts.
    let start_mask = perception::affinity::current().ok();
    pin_threads(&config.threads.search_cores, "threads.search_cores");
    let relocaliser = match GlobalLocalizer::new(&grid, LocalizeParams::from(&config), robot.laser.base_from_laser(), GlobalParams::default()) {
        Ok(global) => Some(Relocaliser::spawn(global).context("cannot start the global localisation thread")?),
        Err(e) => {
            tracing::warn!("no global localisation on {}: {e}", map_yaml.display());
            None
        }
    };
    match (config.threads.cores.is_empty(), &start_mask) {
        (false, _) => pin_threads(&config.threads.cores, "threads.cores"),
        // Only the search was pinned: the rest goes back to where it started.
        (true, Some(mask)) if !config.threads.search_cores.is_empty() => pin_threads(mask, "the starting CPU mask"),
        _ => {}
    }
    let mut global = Global::new(relocaliser, Recovery::new(RecoveryParams::default()));
    let mut lidar = config.lidar.clone();
    if let Some(device) = &args.device {
        lidar.device = device.clone();
    }
    stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()?;
    let p = &args.prefix;
    let mut out = Outputs::open(&node, p)?;
    let odometry = open::<_, Odometry>(&node, p)?.subscriber_builder().create()?;
    let commands = open::<_, Command>(&node, p)?.subscriber_builder().create()?;
    let status = open::<_, Status>(&node, p)?.subscriber_builder().create()?;

    let stop = Arc::new(AtomicBool::new(false));
    let events = spawn_lidar(LidarDriver::new(lidar.clone()), stop.clone())?;
    let mut history = OdomHistory::new(HISTORY_S);
    // When rt-loop's odometry last came (a global fix waits for it: run_global.rs `offer`).
    let mut rt_heard: Option<std::time::Instant> = None;
    let mut initial_pose: Option<Pose2> = None;
    let mut last_fix: Option<Pose2> = None;
    // The newest tracking fix with its scan's stamp: the guess moves it by the model's motion
    // since (odom_history::tracking_guess). Used only while it still is `last_fix` (a global
    // reset or an initial pose replaces that).
    let mut tracked: Option<(Stamp, Pose2)> = None;
    let mut path_index = 0usize;
    let mut lidar_ok = false;
    let mut ready = false;
    let mut last_flags = 0u32;
    let mut record = Box::new(ScanRecord::EMPTY);

    while !stop_signal::requested() {
        let event = match events.recv_timeout(Duration::from_millis(20)) {
            Ok(event) => Some(event),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => anyhow::bail!("the lidar thread ended"),
        };
        while let Some(sample) = odometry.receive()? {
            let o = sample.payload();
            history.push(o.stamp, o.pose_in_map);
            rt_heard = Some(std::time::Instant::now());
        }
        // rt-loop publishes odometry every cycle: half a second without any is not running.
        let rt_loop_up = rt_heard.is_some_and(|t| t.elapsed() < RT_LOOP_SILENT);
        while let Some(sample) = status.receive()? {
            path_index = sample.payload().path_index as usize;
        }
        while let Some(sample) = commands.receive()? {
            let c = *sample.payload();
            match CommandKind::from_u32(c.kind) {
                Some(CommandKind::SetInitialPose) if c.pose_in_map.is_finite() => {
                    initial_pose = Some(c.pose_in_map);
                    last_fix = None;
                    history.clear();
                    pipeline.reset_localization();
                    global.recovery.operator_pose();
                }
                Some(CommandKind::SetGoal) if c.pose_in_map.is_finite() => {
                    let from = last_fix.or(history.latest().map(|(_, p)| p)).or(initial_pose).unwrap_or(c.pose_in_map);
                    match pipeline.set_goal(c.pose_in_map, from, Stamp::now()) {
                        Ok(true) => out.path(pipeline.path())?,
                        Ok(false) => {}
                        Err(e) => tracing::warn!("goal {:?}: {e}", c.pose_in_map),
                    }
                }
                Some(_) => {}
                None => tracing::warn!("robot/command: unknown kind {} ignored", c.kind),
            }
        }
        if global.poll(&mut out, &mut pipeline, &mut history, &mut last_fix)? {
            // Lost on the search's word: tell rt-loop at once, not at the next scan.
            let mut now = out.last_safety;
            now.flags = (now.flags & !flags::LOCALIZED) | global.recovery.flags();
            last_flags = now.flags;
            out.safety(now)?;
        }
        match event {
            Some(LidarEvent::State(state)) => lidar_ok = state == LidarState::Streaming,
            Some(LidarEvent::Scan(scan)) => {
                out.scan_started();
                lidar_ok = true;
                if !ready {
                    println!("perception: ready lidar={}", lidar.device.display());
                    use std::io::Write as _;
                    let _ = std::io::stdout().flush();
                    ready = true;
                }
                let picked = Stamp::now();
                let guess = match global.recovery.mode() {
                    Mode::Searching { .. } => None,
                    Mode::Confirming { fix, .. } => Some(fix),
                    Mode::Tracking if last_fix.is_some() => {
                        let fix = tracked.filter(|(_, pose)| Some(*pose) == last_fix);
                        history.tracking_guess(scan.scan_stamp, fix, MAX_EXTRAPOLATION_S).or(last_fix)
                    }
                    Mode::Tracking => initial_pose,
                };
                let Some(guess) = guess else {
                    // No trusted pose: the too-close verdict and the raw scan; the search thread
                    // gets the scan when it is free.
                    global.offer(&scan, initial_pose, None, rt_loop_up);
                    let result = unposed(&mut pipeline, &scan, path_index);
                    last_flags = publish_safety(&mut out, &scan, &result, false, lidar_ok, global.recovery.flags())?;
                    fill_record(&mut record, &scan, Pose2::default(), &result, picked);
                    out.scan.loan_uninit()?.write_payload(*record).send()?;
                    continue;
                };
                let confirming = matches!(global.recovery.mode(), Mode::Confirming { .. });
                let mut result = pipeline.process(&input(&scan, guess, path_index));
                if pipeline.localized() || confirming {
                    let inliers = result.icp.map(|icp| icp.inlier_ratio);
                    if result.pose_fix.is_none() {
                        let why = result.miss.map(|m| m.to_string()).unwrap_or_default();
                        tracing::debug!("scan {:?} missed the gate from {guess:?} ({:?} of its points near the map): {why}", scan.scan_stamp, inliers);
                    }
                    let verdict = Tracked::of(result.pose_fix.is_some(), result.miss.as_ref());
                    global.tracked_scan(scan.scan_stamp, result.pose_fix.is_some(), result.miss.as_ref());
                    if let Decision::Lost(why) = global.recovery.tracked(verdict, inliers, scan.scan_stamp) {
                        tracing::warn!("lost: {why}; relocalising globally");
                        pipeline.reset_localization();
                        result.pose_fix = None;
                    } else if confirming && global.recovery.mode() == Mode::Tracking {
                        // Confirmed: from here odometry in the new frame guides the match.
                        history.clear();
                    }
                } else {
                    global.recovery.hint_failed(scan.scan_stamp);
                }
                if let (Some(pose), Some(icp)) = (result.pose_fix, result.icp) {
                    last_fix = Some(pose);
                    tracked = Some((scan.scan_stamp, pose));
                    out.fix_seq += 1;
                    let fix = PoseFix {
                        scan_stamp: scan.scan_stamp,
                        scan_received_stamp: scan.received_stamp,
                        publish_stamp: Stamp::ZERO, // stamped by send_fix
                        pose_in_map: pose,
                        rms_m: icp.rms_m,
                        inlier_ratio: icp.inlier_ratio,
                        seq: out.fix_seq,
                        degenerate: icp.degenerate,
                        reset: false,
                        reserved: [0; 6],
                    };
                    out.send_fix(fix)?;
                }
                if result.new_plan {
                    out.path(pipeline.path())?;
                }
                // A missed scan is checked against the tracker's guess ("fits much better
                // somewhere else"); a matched one against its match.
                global.offer(&scan, initial_pose, Some(result.pose_fix.unwrap_or(guess)), rt_loop_up);
                last_flags = publish_safety(&mut out, &scan, &result, true, lidar_ok, global.recovery.flags())?;
                fill_record(&mut record, &scan, guess, &result, picked);
                out.scan.loan_uninit()?.write_payload(*record).send()?;
            }
            None => {}
        }
        if Stamp::now().secs_since(out.last_safety.publish_stamp) > HEARTBEAT_S {
            // No scan: keep rt-loop informed that we live and whether the lidar does. The
            // too-close verdict of the last scan stands (a blind robot does not get "clear").
            let mut beat = out.last_safety;
            beat.flags = if lidar_ok { last_flags } else { last_flags & !flags::LIDAR_OK };
            out.safety(beat)?;
        }
    }
    stop.store(true, Ordering::SeqCst);
    Ok(())
}

/// Pins this thread and the threads it starts from here to `cores` (`[threads]`,
/// perception::affinity). Best effort, like rt-loop's real-time setup: elsewhere (fewer CPUs)
/// they run where they were.
fn pin_threads(cores: &[usize], what: &str) {
    match perception::affinity::pin_to(cores) {
        Ok(()) if cores.is_empty() => {}
        Ok(()) => tracing::info!("{what}: threads pinned to CPUs {cores:?}"),
        Err(e) => tracing::warn!("{what}: {e}; left where they were"),
    }
}

fn input<'a>(scan: &'a LidarScan, guess: Pose2, path_index: usize) -> ScanInput<'a> {
    let front = f64::from(scan.front_step);
    let cluster = f64::from(scan.cluster.max(1));
    // Beam i covers steps first + i·cluster …; its angle is that of the group's centre step.
    let first = f64::from(scan.first_step) + (cluster - 1.0) / 2.0;
    let geometry = ScanGeometry {
        start_angle: (first - front) * scan.step_angle_rad,
        angle_increment: cluster * scan.step_angle_rad,
        max_range: 0.0,
    };
    ScanInput { ranges_mm: scan.ranges(), geometry, scan_stamp: scan.scan_stamp, guess, path_index }
}
