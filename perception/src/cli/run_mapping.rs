//! `perception run --mapping` (issue 12): the composition of mapping mode. The same lidar
//! thread, channels and heartbeat as with a map; per scan [`Mapper`] instead of the pipeline,
//! no planning. Every `robot/safety` carries `flags::MAPPING`; `LOCALIZED` means the scan matched
//! the local submaps. Pose fixes are published only for good matches (a doubtful one is counted,
//! never sent).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Result;
use iceoryx2::prelude::*;
use perception::lidar::{LidarDriver, LidarState};
use perception::mapping::{InitialPoseGate, Mapper};
use perception::odom_history::OdomHistory;
use perception::pipeline::ScanResult;
use shared_types::channel::open;
use shared_types::channels::{safety::flags, Command, CommandKind, Odometry, PoseFix, Safety, ScanRecord};
use shared_types::config::{PerceptionConfig, RobotConfig};
use shared_types::{stop_signal, Stamp};

use super::{fill_record, input, spawn_lidar, Args, LidarEvent, Outputs, HEARTBEAT_S, HISTORY_S, MAX_EXTRAPOLATION_S};

/// Runs mapping mode until SIGINT/SIGTERM.
pub(super) fn run(args: &Args, config: &PerceptionConfig, robot: &RobotConfig) -> Result<()> {
    let mut lidar = config.lidar.clone();
    if let Some(device) = &args.device {
        lidar.device = device.clone();
    }
    let mut mapper = Mapper::new(config, robot);
    stop_signal::install()?;
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()?;
    let p = &args.prefix;
    let mut out = Outputs::open(&node, p)?;
    let odometry = open::<_, Odometry>(&node, p)?.subscriber_builder().create()?;
    let commands = open::<_, Command>(&node, p)?.subscriber_builder().create()?;
    let stop = Arc::new(AtomicBool::new(false));
    let events = spawn_lidar(LidarDriver::new(lidar.clone()), stop.clone())?;
    let mut history = OdomHistory::new(HISTORY_S);
    let mut gate = InitialPoseGate::default();
    let mut lidar_ok = false;
    let mut ready = false;
    let mut last_flags = flags::MAPPING;
    let mut record = Box::new(ScanRecord::EMPTY);
    tracing::info!("mapping mode: no map, local scan matching, no planning");

    while !stop_signal::requested() {
        let event = match events.recv_timeout(Duration::from_millis(20)) {
            Ok(event) => Some(event),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => anyhow::bail!("the lidar thread ended"),
        };
        while let Some(sample) = odometry.receive()? {
            let o = sample.payload();
            if gate.admit(o.stamp, o.pose_in_map) {
                history.push(o.stamp, o.pose_in_map);
            }
        }
        while let Some(sample) = commands.receive()? {
            let c = sample.payload();
            if CommandKind::from_u32(c.kind) == Some(CommandKind::SetInitialPose) && c.pose_in_map.is_finite() {
                // The operator placed the robot: the local frame starts again there, from
                // rt-loop's first odometry that carries the pose.
                mapper.reset();
                history.clear();
                gate.set(c.pose_in_map, c.stamp);
            }
        }
        match event {
            Some(LidarEvent::State(state)) => lidar_ok = state == LidarState::Streaming,
            Some(LidarEvent::Scan(scan)) => {
                lidar_ok = true;
                if !ready {
                    println!("perception: ready lidar={} mapping", lidar.device.display());
                    use std::io::Write as _;
                    let _ = std::io::stdout().flush();
                    ready = true;
                }
                let picked = Stamp::now();
                let scan_input = input(&scan, Default::default(), 0);
                let mut result = ScanResult::default();
                let guess = history.at(scan.scan_stamp, MAX_EXTRAPOLATION_S);
                match guess {
                    Some(guess) => {
                        let mapped = mapper.process(scan_input.ranges_mm, &scan_input.geometry, guess);
                        result.too_close = mapped.too_close;
                        result.pose_in_map = mapped.pose_in_map;
                        result.pose_fix = mapped.pose_fix;
                        result.points_in_map = mapped.points_in_map;
                        if let Some(pose) = mapped.pose_fix {
                            out.fix_seq += 1;
                            let fix = PoseFix {
                                scan_stamp: scan.scan_stamp,
                                scan_received_stamp: scan.received_stamp,
                                publish_stamp: Stamp::ZERO, // stamped by send_fix
                                pose_in_map: pose,
                                rms_m: mapped.rms_m,
                                inlier_ratio: mapped.inlier_ratio,
                                seq: out.fix_seq,
                                degenerate: false,
                                reset: false,
                                reserved: [0; 6],
                            };
                            out.send_fix(fix)?;
                        }
                    }
                    // No model pose yet (rt-loop not up): the verdict alone.
                    None => result.too_close = mapper.check_only(scan_input.ranges_mm, &scan_input.geometry),
                }
                let mut f = flags::MAPPING;
                if lidar_ok {
                    f |= flags::LIDAR_OK;
                }
                if result.pose_fix.is_some() {
                    f |= flags::LOCALIZED;
                }
                let verdict = result.too_close;
                if verdict.is_some_and(|v| v.turn_left_blocked) {
                    f |= flags::TURN_LEFT_BLOCKED;
                }
                if verdict.is_some_and(|v| v.turn_right_blocked) {
                    f |= flags::TURN_RIGHT_BLOCKED;
                }
                out.safety(Safety {
                    scan_stamp: scan.scan_stamp,
                    nearest_m: verdict.map_or(f64::INFINITY, |v| v.nearest_m),
                    beams_inside: verdict.map_or(0, |v| v.beams_inside),
                    flags: f,
                    too_close: verdict.is_some_and(|v| v.too_close),
                    ..Safety::default()
                })?;
                last_flags = f;
                // A scan without a model pose is not published: its record would carry the
                // origin as the pose it was taken at, and the recording would map it there.
                if guess.is_some() {
                    fill_record(&mut record, &scan, result.pose_in_map, &result, picked);
                    out.scan.loan_uninit()?.write_payload(*record).send()?;
                }
            }
            None => {}
        }
        if Stamp::now().secs_since(out.last_safety.publish_stamp) > HEARTBEAT_S {
            let mut beat = out.last_safety;
            beat.flags = if lidar_ok { last_flags } else { last_flags & !flags::LIDAR_OK };
            out.safety(beat)?;
        }
    }
    stop.store(true, Ordering::SeqCst);
    if mapper.doubtful > 0 {
        tracing::info!("mapping mode: {} doubtful scan matches were not sent as pose fixes", mapper.doubtful);
    }
    Ok(())
}
