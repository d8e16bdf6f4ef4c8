//! The LOST rule with unknown objects in view (issue 13, the soak's false LOST): boxes the map
//! does not have, close around a correctly tracked robot, take more than 40 % of its beams; the
//! scans must not count as contradicting the map and the robot must not go LOST. The same boxes
//! around a kidnapped robot (0.8 m sideways and 90°, the e2e kidnap) must still make it LOST.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::occlusion::through_walls;
use perception::localize::{filtered_points, map_cloud, LocalizeParams, Localizer};
use perception::relocalise::{Decision, Recovery, RecoveryParams, Tracked};
use shared_types::map::OccupancyGrid;
use shared_types::{Pose2, Stamp};

/// The robot in the lab's lower half …
const TRUTH: Pose2 = Pose2 { x: 2.0, y: 1.6, theta: 0.3 };

/// … boxed in on three sides, 0.4–0.6 m off, by boxes the map does not have.
fn boxed_in() -> OccupancyGrid {
    let mut world = fx::lab();
    fx::add_box(&mut world, 2.5, 1.3, 2.7, 2.1);
    fx::add_box(&mut world, 1.6, 2.1, 2.3, 2.3);
    fx::add_box(&mut world, 1.6, 0.9, 2.3, 1.1);
    world
}

/// The fraction of the beams from `pose` that `world` ends more than 5 cm short of the map.
fn occluded_fraction(world: &OccupancyGrid, pose: Pose2) -> f64 {
    let (seen, mapped) = (fx::scan(world, pose, fx::laser_mount(), 0.0, 1), fx::scan(&fx::lab(), pose, fx::laser_mount(), 0.0, 1));
    let short = seen.iter().zip(&mapped).filter(|(s, m)| **s > 0.0 && (**m == 0.0 || **s < **m - 0.05)).count();
    short as f64 / seen.len() as f64
}

/// The fraction of the points of a scan of `world` from `truth` that lie beyond a wall of the
/// map placed at `belief`.
fn through_fraction(world: &OccupancyGrid, truth: Pose2, belief: Pose2) -> f64 {
    let cfg = fx::perception_config();
    let points = filtered_points(&fx::scan(world, truth, fx::laser_mount(), 0.01, 7), &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    through_walls(&map_cloud(&fx::lab()).unwrap(), &points, belief, &fx::laser_mount()) as f64 / points.len() as f64
}

/// Tracks `scans` scans of `world` taken at `truth` from the believed `belief` (the robot's
/// model pose: a correct track or the pose before a kidnap), after five good scans of the empty
/// lab at `belief`; returns each scan's verdict and the first LOST decision.
fn track(world: &OccupancyGrid, truth: Pose2, belief: Pose2, scans: u64) -> (Vec<Tracked>, Option<String>) {
    let cfg = fx::perception_config();
    let mut localizer = Localizer::new(map_cloud(&fx::lab()).unwrap(), LocalizeParams::from(&cfg), fx::laser_mount());
    let mut recovery = Recovery::new(RecoveryParams::default());
    recovery.operator_pose();
    let mut stamp = 0;
    let mut step = |localizer: &mut Localizer, recovery: &mut Recovery, grid: &OccupancyGrid, at: Pose2, seed: u64| {
        let outcome = localizer.process(&fx::scan(grid, at, fx::laser_mount(), 0.01, seed), &fx::GEOMETRY, belief).unwrap();
        let verdict = Tracked::of(outcome.localized, outcome.miss.as_ref());
        eprintln!("{verdict:?}: {}", outcome.miss.map(|m| m.to_string()).unwrap_or_default());
        stamp += 100_000_000;
        (verdict, recovery.tracked(verdict, outcome.refined.map(|r| r.icp.inlier_ratio), Stamp::from_nanos(stamp)))
    };
    for seed in 0..5 {
        let (verdict, _) = step(&mut localizer, &mut recovery, &fx::lab(), belief, 100 + seed);
        assert_eq!(verdict, Tracked::Fix, "the empty lab at the believed pose must track");
    }
    let mut verdicts = Vec::new();
    for seed in 0..scans {
        let (verdict, decision) = step(&mut localizer, &mut recovery, world, truth, seed);
        verdicts.push(verdict);
        if let Decision::Lost(why) = decision {
            return (verdicts, Some(why));
        }
    }
    (verdicts, None)
}

#[test]
fn boxes_taking_over_40_percent_of_the_beams_do_not_make_a_tracked_robot_lost() {
    let world = boxed_in();
    let occluded = occluded_fraction(&world, TRUTH);
    assert!(occluded > 0.4, "the boxes must take over 40 % of the beams: {occluded:.2}");
    // The model pose 1 cm and 0.3° off the truth: dead reckoning between fixes.
    let belief = Pose2::new(TRUTH.x + 0.008, TRUTH.y - 0.006, TRUTH.theta + 0.005);
    let through = through_fraction(&world, TRUTH, belief);
    eprintln!("beyond a wall at the belief: {:.1} %", through * 1e2);
    assert!(through < 0.01, "at a belief 1 cm off hardly a beam crosses a wall: {through:.3}");
    let (verdicts, lost) = track(&world, TRUTH, belief, 10);
    assert_eq!(lost, None, "a robot 1 cm off with boxes around is not lost ({verdicts:?})");
    assert!(verdicts.iter().all(|v| *v != Tracked::Contradicts), "occluders do not contradict the map: {verdicts:?}");
}

#[test]
fn the_same_boxes_around_a_kidnapped_robot_still_make_it_lost() {
    let world = boxed_in();
    // The e2e kidnap: 0.8 m sideways and 90°, nothing told; the belief is the pose before it.
    let belief = Pose2::new(TRUTH.x, TRUTH.y + 0.8, TRUTH.theta - std::f64::consts::FRAC_PI_2);
    let through = through_fraction(&world, TRUTH, belief);
    eprintln!("beyond a wall at the belief: {:.1} %", through * 1e2);
    assert!(through > 0.1, "at the pose before the kidnap many beams cross walls: {through:.3}");
    let (verdicts, lost) = track(&world, TRUTH, belief, 5);
    let why = lost.unwrap_or_else(|| panic!("the kidnap went unnoticed: {verdicts:?}"));
    assert!(verdicts.len() <= 3, "lost after {} scans: {why}", verdicts.len());
}

#[test]
fn a_kidnap_in_the_empty_lab_is_still_lost() {
    let belief = Pose2::new(TRUTH.x, TRUTH.y + 0.8, TRUTH.theta - std::f64::consts::FRAC_PI_2);
    let (verdicts, lost) = track(&fx::lab(), TRUTH, belief, 5);
    let why = lost.unwrap_or_else(|| panic!("the kidnap went unnoticed: {verdicts:?}"));
    assert!(verdicts.len() <= 3, "lost after {} scans: {why}", verdicts.len());
}
