//! Closed loop of the too-close check for a turn (issue 17, thesis §6 step 2): rt-loop's
//! controller turning in place next to a box, the simulator's world casting the lidar's beams
//! and checking contact, perception's too-close zone judging every scan. The depot run (seed 1
//! run 12) touched `box3` turning in place with the box's edge 0.22–0.30 m from the robot's
//! centre: outside outline + margin, inside the 0.31 m circle the corners sweep. A box the
//! lidar sees is stopped for by the outline zone too (it must cross the 5 cm band first); the
//! turn zones stop the turn earlier and only the way it is blocked. What lies behind the laser's
//! ±120° (the rear corners' whole sweep) neither zone sees.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

mod common;

use perception::localize::{ScanGeometry, TooCloseZone};
use rt_loop::Controller;
use shared_types::channels::safety::flags;
use shared_types::channels::status::reason;
use shared_types::channels::{Command, CommandKind, PathPoint, PoseFix, Safety, TimedPath};
use shared_types::config::{self, repo_configs_dir, PerceptionConfig, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};
use sim::world::{Shape, World};

/// The URG-04LX: 682 beams of 360°/1024 over ±120° (scip2.md).
const BEAMS: usize = 682;
const STEP: f64 = std::f64::consts::TAU / 1024.0;

struct Outcome {
    /// What the footprint touched first, and when (s).
    contact: Option<(String, f64)>,
    state: RunState,
    reason: u32,
    /// Heading turned (rad) and distance driven (m) by the end.
    turned: f64,
    driven: f64,
}

/// Drives `seconds` of a run from `start` along a straight path to +x, perception's verdict
/// every 100 ms from the world's ranges; `honour_turn_zone: false` sends the verdict as main
/// did (no turn flags).
fn drive(world: &World, start: Pose2, seconds: f64, honour_turn_zone: bool) -> Outcome {
    let dir = repo_configs_dir().join("fast");
    let cfg: RtLoopConfig = config::load(&dir.join("rt-loop.toml")).unwrap();
    let robot: RobotConfig = config::load(&dir.join("robot.toml")).unwrap();
    let perception: PerceptionConfig = config::load(&dir.join("perception.toml")).unwrap();
    let geometry = ScanGeometry { start_angle: -((BEAMS - 1) as f64) / 2.0 * STEP, angle_increment: STEP, max_range: 5.6 };
    let base_from_laser = robot.laser.base_from_laser();
    let zone = TooCloseZone::new(&robot.geometry, &base_from_laser, &geometry, BEAMS, &perception.too_close, perception.filters.self_hit_radius_m);
    let mut c = Controller::new(&cfg, &robot, start);
    let mut path = Box::new(TimedPath::EMPTY);
    path.plan_id = 1;
    path.len = 301;
    for i in 0..301 {
        path.points[i] = PathPoint { x: start.x + 0.01 * i as f64, y: start.y, t: 0.05 * i as f64 };
    }
    path.goal = Pose2::new(start.x + 3.0, start.y, 0.0);
    let mut now = Stamp::from_secs_f64(100.0);
    let mut truth = start;
    let (mut turned, mut driven) = (0.0, 0.0);
    let mut seq = 0;
    let mut verdict = |c: &mut Controller, now: Stamp, truth: Pose2| {
        let laser = truth.compose(&base_from_laser);
        let ranges: Vec<f64> = (0..BEAMS).map(|i| world.cast(laser.x, laser.y, laser.theta + geometry.angle(i), 0.0, 5.6).unwrap_or(f64::INFINITY)).collect();
        let v = zone.check(&ranges);
        let mut turn = 0;
        if honour_turn_zone && v.turn_left_blocked {
            turn |= flags::TURN_LEFT_BLOCKED;
        }
        if honour_turn_zone && v.turn_right_blocked {
            turn |= flags::TURN_RIGHT_BLOCKED;
        }
        seq += 1;
        c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: v.nearest_m, beams_inside: v.beams_inside, flags: flags::LOCALIZED | flags::LIDAR_OK | turn, seq, too_close: v.too_close, ..Default::default() });
        c.pose_fix(now, &PoseFix { scan_stamp: now, publish_stamp: now, pose_in_map: truth, rms_m: 0.01, inlier_ratio: 0.9, seq, ..Default::default() });
    };
    c.path(now, &path);
    verdict(&mut c, now, truth);
    c.command(now, &Command { stamp: now, seq: 1, kind: CommandKind::Start as u32, ..Default::default() });
    assert_eq!(c.state(), RunState::Aligning);
    for k in 1..=(seconds * 1000.0) as u64 {
        // The plant: the wheels do what the last cycle commanded (perfect odometry).
        let out = c.output();
        truth = Pose2::new(truth.x + out.v * 0.001 * truth.theta.cos(), truth.y + out.v * 0.001 * truth.theta.sin(), truth.theta + out.omega * 0.001);
        turned += (out.omega * 0.001).abs();
        driven += (out.v * 0.001).abs();
        now = now.add_nanos(1_000_000);
        if let Some(what) = world.footprint_blocked(truth, 0.0) {
            return Outcome { contact: Some((what, k as f64 * 1e-3)), state: c.state(), reason: c.reason(), turned, driven };
        }
        if k % 100 == 0 {
            verdict(&mut c, now, truth);
        }
        c.step(now, 0.001);
    }
    Outcome { contact: None, state: c.state(), reason: c.reason(), turned, driven }
}

/// A box whose near edge lies 0.28 m to the robot's right (heading +y): 0.055 m from the
/// body's side (outline + 0.05 m margin does not see it), inside the corners' 0.31 m reach.
fn box_beside() -> World {
    let b = common::fixed("box3", Shape::Box { half_x: 0.1, half_y: 0.1, yaw: 0.0 }, 0.38, 0.0);
    common::world(&[], vec![b])
}

#[test]
fn a_turn_in_place_next_to_a_box_stops_before_contact() {
    let world = box_beside();
    // Heading +y, the path along +x: Aligning turns clockwise, the front-right corner into the
    // box (the footprint would touch it after about 21°).
    let start = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let now = drive(&world, start, 8.0, true);
    assert!(now.contact.is_none(), "touched {:?}", now.contact);
    assert_eq!((now.state, now.reason), (RunState::Blocked, reason::TOO_CLOSE));
    assert!(now.turned < 0.1, "the right turn zone refuses the turn at once: turned {:.1}°", now.turned.to_degrees());
    // Main's verdict (outline + margin only) stops it too, but later: the box, seen, enters the
    // 5 cm band before the footprint reaches it (the turn closes it at 0.12 m/s, 4 verdicts).
    let outline_only = drive(&world, start, 8.0, false);
    eprintln!("outline zone alone: {:?} after turning {:.1}°; with the turn zones {:.1}°", outline_only.contact, outline_only.turned.to_degrees(), now.turned.to_degrees());
    assert!(outline_only.contact.is_none() && outline_only.state == RunState::Blocked);
    assert!(now.turned < outline_only.turned, "the turn zone stops the turn earlier");
}

#[test]
fn a_robot_beside_a_box_may_still_drive_straight_away() {
    // Heading +x, the box 0.055 m off its right side: inside the right turn zone, so right turns
    // are refused, but the straight path ahead is driven.
    let b = common::fixed("box3", Shape::Box { half_x: 0.1, half_y: 0.1, yaw: 0.0 }, 0.0, -0.38);
    let world = common::world(&[], vec![b]);
    let out = drive(&world, Pose2::new(0.0, 0.0, 0.0), 4.0, true);
    assert!(out.contact.is_none(), "touched {:?}", out.contact);
    assert!(out.driven > 0.3, "drove only {:.3} m (state {:?}, reason {})", out.driven, out.state, out.reason);
    assert_eq!(out.state, RunState::Following);
}

#[test]
fn without_a_box_the_same_turn_completes() {
    let world = common::world(&[], vec![]);
    let out = drive(&world, Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), 8.0, true);
    assert!(out.contact.is_none() && out.state == RunState::Following, "{:?} {:?}", out.contact, out.state);
}
