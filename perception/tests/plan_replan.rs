//! Replanning per scan: obstacle-on-path detection, a detour with a new plan id, obstacles at
//! the goal, a split room ("no path", old path kept, retried), and obstacles that leave.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod plan_common;

use perception::plan::{check_path, Decision, PathBlock, ReplanReason, Replanner};
use plan_common::*;
use shared_types::channels::{PathPoint, TimedPath};
use shared_types::{Pose2, Stamp};

const RES: f64 = 0.1;
const SAFETY: f64 = 0.3;

fn line_path(from: (f64, f64), to: (f64, f64), n: usize) -> Vec<PathPoint> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            PathPoint { x: from.0 + u * (to.0 - from.0), y: from.1 + u * (to.1 - from.1), t: i as f64 }
        })
        .collect()
}

#[test]
fn obstacle_on_path_detection() {
    let path = line_path((0.5, 1.5), (3.5, 1.5), 31);
    let goal = (3.5, 1.5);
    let (r, gr) = (0.2, 0.42);
    let check = |from: usize, pts: &[(f64, f64)]| check_path(&path, from, pts.iter().copied(), r, goal, gr);
    assert_eq!(check(0, &[(2.0, 1.6)]), PathBlock::Ahead { path_index: 14 }, "0.1 m beside the path");
    assert_eq!(check(0, &[(2.0, 1.75)]), PathBlock::Clear, "0.25 m beside the path: outside safety − margin");
    assert_eq!(check(20, &[(1.0, 1.5)]), PathBlock::Clear, "on the path, but behind the robot");
    assert_eq!(check(5, &[(1.0, 1.5)]), PathBlock::Ahead { path_index: 5 }, "just ahead of the robot");
    assert_eq!(check(0, &[(3.45, 1.5)]), PathBlock::AtGoal, "at the goal");
    assert_eq!(check(0, &[(3.45, 1.5), (2.5, 1.4)]), PathBlock::Ahead { path_index: 19 }, "the goal does not hide another");
    assert_eq!(check(31, &[(3.5, 1.5)]), PathBlock::Clear, "nothing ahead at the end of the path");
}

/// A 4 m × 3 m room, the robot at (0.5, 1.5) heading for (3.5, 1.5).
fn setup() -> (Replanner, Box<TimedPath>, Pose2) {
    let g = grid(40, 30, RES, &[]);
    let mut r = Replanner::new(&g, settings(SAFETY)).unwrap();
    let mut path = empty_path();
    let start = Pose2::new(0.5, 1.5, 0.0);
    r.plan_to(start, Pose2::new(3.5, 1.5, 0.0), Stamp::ZERO, &mut path).unwrap();
    assert_eq!(path.plan_id, 1);
    (r, path, start)
}

fn points(path: &TimedPath) -> Vec<(f64, f64)> {
    path.valid_points().iter().map(|p| (p.x, p.y)).collect()
}

#[test]
fn an_obstacle_on_the_path_gives_a_detour_and_when_it_leaves_the_original_path_returns() {
    let (mut r, mut path, pose) = setup();
    let original = points(&path);
    let persistence = r.planner().settings().config.obstacle_persistence_s;
    let box_pts: Vec<(f64, f64)> = [(2.0, 1.45), (2.0, 1.55), (2.1, 1.5)].to_vec();
    let d = r.on_scan(0.0, &box_pts, pose, 0, Stamp::ZERO, &mut path);
    assert!(matches!(d, Decision::NewPlan { plan_id: 2, reason: ReplanReason::Obstacle, .. }), "{d:?}");
    path.check().unwrap();
    // The detour keeps the safety distance from every obstacle point.
    for p in path.valid_points() {
        for &(ox, oy) in &box_pts {
            assert!((p.x - ox).hypot(p.y - oy) >= SAFETY - RES, "({}, {}) is too close to ({ox}, {oy})", p.x, p.y);
        }
    }
    assert!(length(&path) > 3.0 + 0.01, "a detour is longer than the straight line");
    // Seen again: still avoided, nothing to do.
    assert_eq!(r.on_scan(0.5, &box_pts, pose, 0, Stamp::ZERO, &mut path), Decision::Keep);
    assert_eq!(path.plan_id, 2);
    // Gone from the scans but within the persistence: kept.
    assert_eq!(r.on_scan(0.5 + persistence * 0.9, &[], pose, 0, Stamp::ZERO, &mut path), Decision::Keep);
    assert_eq!(r.overlay().len(), 3);
    // Expired: cleared, and the plan returns to the original.
    let d = r.on_scan(0.5 + persistence * 1.1, &[], pose, 0, Stamp::ZERO, &mut path);
    assert!(matches!(d, Decision::NewPlan { plan_id: 3, reason: ReplanReason::Cleared, .. }), "{d:?}");
    assert!(r.overlay().is_empty());
    assert_eq!(points(&path), original);
}

#[test]
fn an_obstacle_at_the_goal_keeps_the_path() {
    let (mut r, mut path, pose) = setup();
    let before = path.clone();
    let d = r.on_scan(0.0, &[(3.45, 1.5)], pose, 0, Stamp::ZERO, &mut path);
    assert_eq!(d, Decision::KeepObstacleAtGoal);
    assert_eq!(*path, *before);
}

#[test]
fn a_split_room_reports_no_path_keeps_the_old_path_and_retries() {
    let (mut r, mut path, pose) = setup();
    let before = path.clone();
    let wall: Vec<(f64, f64)> = (0..30).map(|i| (2.0, 0.05 + i as f64 * 0.1)).collect();
    for t in [0.0, 0.1, 0.2] {
        let d = r.on_scan(t, &wall, pose, 0, Stamp::ZERO, &mut path);
        assert!(matches!(d, Decision::NoPath(perception::plan::PlanError::NoPath)), "{d:?}");
        assert_eq!(*path, *before, "the old path is kept");
    }
    // The wall leaves: the old path is free again and stays in force.
    let d = r.on_scan(10.0, &[], pose, 0, Stamp::ZERO, &mut path);
    assert_eq!(d, Decision::Keep);
    assert_eq!(*path, *before);
}

#[test]
fn the_replan_starts_from_the_current_pose() {
    let (mut r, mut path, _) = setup();
    let pose = Pose2::new(1.2, 1.5, 0.0);
    let index = path.valid_points().iter().position(|p| p.x >= 1.2).unwrap();
    let d = r.on_scan(0.0, &[(2.0, 1.5)], pose, index, Stamp::ZERO, &mut path);
    assert!(matches!(d, Decision::NewPlan { .. }), "{d:?}");
    let first = path.points[0];
    assert!((first.x - 1.2).abs() < 1e-9 && (first.y - 1.5).abs() < 1e-9, "starts at the pose: {first:?}");
}
