//! Tracking with unknown objects in view (issue 13, the soak's stalls): scans from soak seed 1
//! run 12 (depot, four boxes and a moving disc around the goal), re-rendered by the simulator at
//! the model poses where the live run's scans were refused (`tests/data/occluded_depot.clf`,
//! TRUEPOS known). 40–50 % of their points lie on boxes, short of the map's walls; the map
//! explains the rest. The gate judges the wall points ([`perception::localize::wall_match`]) and
//! accepts them within 2 cm; a scan with fewer than 50 points on walls, or one that sees only
//! boxes, is still refused, and the boxes never excuse a wrong pose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::occlusion::split_occluders;
use perception::localize::wall_match::{match_on_walls, WallMiss};
use perception::localize::{filtered_points, map_cloud, LocalizeParams, Localizer, ScanGeometry};
use shared_types::carmen::{read_log, scans_with_truth, LaserScan};
use shared_types::map::load_map;
use shared_types::Pose2;

/// The fixture's scans with their true poses.
fn fixture() -> Vec<(Pose2, LaserScan)> {
    let path = fx::repo().join("perception/tests/data/occluded_depot.clf");
    let out: Vec<(Pose2, LaserScan)> = scans_with_truth(read_log(&path).unwrap()).into_iter().map(|(scan, truth)| (truth.unwrap(), scan)).collect();
    assert_eq!(out.len(), 7, "the fixture's scans");
    out
}

fn geometry(scan: &LaserScan) -> ScanGeometry {
    ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range }
}

fn depot_localizer() -> Localizer {
    let (_, grid) = load_map(&fx::repo().join("maps/nav2-depot.yaml")).unwrap();
    Localizer::new(map_cloud(&grid).unwrap(), LocalizeParams::from(&fx::perception_config()), fx::laser_mount())
}

/// The model pose 1 cm and 0.3° off the truth: dead reckoning between fixes.
fn off(truth: Pose2) -> Pose2 {
    Pose2::new(truth.x + 0.008, truth.y - 0.006, truth.theta + 0.005)
}

#[test]
fn scans_with_boxes_in_view_are_accepted_at_the_true_pose() {
    let cfg = fx::perception_config();
    let mut localizer = depot_localizer();
    for (i, (truth, scan)) in fixture().iter().take(6).enumerate() {
        // The boxes take a large share of the scan: the case the gate refused.
        let points = filtered_points(&scan.ranges, &geometry(scan), &fx::laser_mount(), &cfg.filters).unwrap();
        let split = split_occluders(localizer.map(), &points, *truth, &fx::laser_mount(), cfg.obstacles.extraction_distance_m);
        let share = split.occluders as f64 / points.len() as f64;
        assert!(share > 0.3, "scan {i}: boxes must take a large share of the points: {share:.2}");
        assert_eq!(split.through, 0, "scan {i}: at the truth no point lies beyond a wall");
        localizer.forget_previous();
        let outcome = localizer.process(&scan.ranges, &geometry(scan), off(*truth)).unwrap();
        assert!(outcome.localized, "scan {i} at {truth:?}: refused: {}", outcome.miss.map(|m| m.to_string()).unwrap_or_default());
        let error = outcome.pose_in_map.distance_to(truth);
        let heading = (outcome.pose_in_map.theta - truth.theta).abs();
        assert!(error < 0.02 && heading < 1f64.to_radians(), "scan {i}: {error:.4} m, {heading:.4} rad off the truth");
        // The boxes stay obstacles for the planner.
        assert!(outcome.obstacles_in_map.len() >= split.occluders, "scan {i}: the box points are the obstacles");
    }
}

#[test]
fn too_few_wall_points_are_refused() {
    // At the goal, boxes all round: 70 points, about 40 on walls, fewer than the gate's 50.
    let (truth, scan) = fixture().pop().unwrap();
    let mut localizer = depot_localizer();
    let outcome = localizer.process(&scan.ranges, &geometry(&scan), off(truth)).unwrap();
    assert!(!outcome.localized, "a match on {} wall points was accepted", outcome.matched_in_base.len());
    let cfg = fx::perception_config();
    let points = filtered_points(&scan.ranges, &geometry(&scan), &fx::laser_mount(), &cfg.filters).unwrap();
    let why = match_on_walls(localizer.map(), localizer.params(), &fx::laser_mount(), &points, off(truth), 0.05).unwrap_err();
    assert!(matches!(why, WallMiss::TooFewMapPoints { wall, .. } if wall < 50), "{why:?}");
}

#[test]
fn a_scan_of_boxes_only_is_refused() {
    // The robot in the lab boxed in on every side, 0.3–0.5 m off: no beam reaches a wall.
    let truth = Pose2::new(2.0, 1.6, 0.3);
    let mut world = fx::lab();
    fx::add_box(&mut world, 1.5, 1.1, 2.5, 1.2);
    fx::add_box(&mut world, 1.5, 2.0, 2.5, 2.1);
    fx::add_box(&mut world, 1.5, 1.1, 1.6, 2.1);
    fx::add_box(&mut world, 2.4, 1.1, 2.5, 2.1);
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let ranges = fx::scan(&world, truth, fx::laser_mount(), 0.01, 3);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let split = split_occluders(&map, &points, truth, &fx::laser_mount(), cfg.obstacles.extraction_distance_m);
    assert!(split.occluders > 50 && split.wall.len() < 10, "boxes only: {} occluders, {} wall points", split.occluders, split.wall.len());
    let mut localizer = Localizer::new(map, LocalizeParams::from(&cfg), fx::laser_mount());
    let outcome = localizer.process(&ranges, &fx::GEOMETRY, off(truth)).unwrap();
    assert!(!outcome.localized, "a scan of boxes only gave a fix at {:?}", outcome.pose_in_map);
}

#[test]
fn the_boxes_do_not_excuse_a_wrong_pose() {
    // The fixture's scans placed 0.8 m sideways and 90° off (the e2e kidnap): refused, and
    // the beams through walls show it.
    let cfg = fx::perception_config();
    let mut localizer = depot_localizer();
    for (i, (truth, scan)) in fixture().iter().take(6).enumerate() {
        let wrong = Pose2::new(truth.x - 0.8 * truth.theta.sin(), truth.y + 0.8 * truth.theta.cos(), truth.theta + std::f64::consts::FRAC_PI_2);
        localizer.forget_previous();
        let outcome = localizer.process(&scan.ranges, &geometry(scan), wrong).unwrap();
        let error = outcome.pose_in_map.distance_to(truth);
        assert!(!outcome.localized || error < 0.05, "scan {i}: accepted {error:.3} m off the truth");
        let points = filtered_points(&scan.ranges, &geometry(scan), &fx::laser_mount(), &cfg.filters).unwrap();
        assert!(match_on_walls(localizer.map(), localizer.params(), &fx::laser_mount(), &points, wrong, 0.05).is_err(), "scan {i}: matched on walls at the wrong pose");
    }
}
