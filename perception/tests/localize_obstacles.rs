//! The unknown-obstacle filter (thesis §6.5) and the second pass (§6.7) separate a box placed in
//! the room from the walls, and the match stays accurate with the box in view.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{extract_obstacles, filtered_points, map_cloud, unknown_object_filter, Cloud, LocalizeParams, Localizer};
use shared_types::Pose2;

/// The lab with a 0.4 m × 0.4 m box at (1.5…1.9, 3.3…3.7) that the map does not have.
fn lab_with_box() -> shared_types::map::OccupancyGrid {
    let mut world = fx::lab();
    fx::add_box(&mut world, 1.5, 3.3, 1.9, 3.7);
    world
}

fn near_box(p: [f64; 2]) -> bool {
    (1.48..=1.92).contains(&p[0]) && (3.28..=3.72).contains(&p[1])
}

#[test]
fn filter_removes_the_box_and_keeps_the_walls() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truth = Pose2::new(1.0, 3.0, 0.6);
    let ranges = fx::scan(&lab_with_box(), truth, fx::laser_mount(), 0.005, 1);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let on_box = points.iter().filter(|p| near_box(truth.transform_point(p[0], p[1]).into())).count();
    assert!(on_box > 10, "the box must be in view: {on_box}");
    let kept = unknown_object_filter(&points, &truth, None, &map, &cfg.obstacles);
    let kept_on_box = kept.iter().filter(|p| {
        let (x, y) = truth.transform_point(p[0], p[1]);
        // Box points within d2 = 0.3 m of the map would be kept; this box is ≥ 0.5 m from all.
        near_box([x, y])
    });
    assert_eq!(kept_on_box.count(), 0);
    assert_eq!(kept.len(), points.len() - on_box, "every wall point kept");
}

#[test]
fn what_the_previous_scan_saw_is_kept() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truth = Pose2::new(1.0, 3.0, 0.6);
    let points = filtered_points(&fx::scan(&lab_with_box(), truth, fx::laser_mount(), 0.0, 1), &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let in_map: Vec<[f64; 2]> = points.iter().map(|p| truth.transform_point(p[0], p[1]).into()).collect();
    let previous = Cloud::without_normals(in_map, "previous scan").unwrap();
    // d1 small for every point: nothing is an unknown object (the thesis's AND).
    assert_eq!(unknown_object_filter(&points, &truth, Some(&previous), &map, &cfg.obstacles).len(), points.len());
}

#[test]
fn second_pass_returns_the_box_in_map_coordinates() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truth = Pose2::new(1.0, 3.0, 0.6);
    let points = filtered_points(&fx::scan(&lab_with_box(), truth, fx::laser_mount(), 0.005, 1), &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let obstacles = extract_obstacles(&points, &truth, &map, cfg.obstacles.extraction_distance_m);
    assert!(obstacles.len() > 10, "{}", obstacles.len());
    assert!(obstacles.iter().all(|&p| near_box(p)), "{obstacles:?}");
    // Faces seen from (1, 3): the west face x = 1.5 and the south face y = 3.3.
    assert!(obstacles.iter().any(|p| (p[0] - 1.5).abs() < 0.02) && obstacles.iter().any(|p| (p[1] - 3.3).abs() < 0.02));
}

#[test]
fn localizer_matches_accurately_with_the_box_in_view() {
    let cfg = fx::perception_config();
    let world = lab_with_box();
    let mut localizer = Localizer::new(map_cloud(&fx::lab()).unwrap(), LocalizeParams::from(&cfg), fx::laser_mount());
    for (k, truth) in [Pose2::new(1.0, 3.0, 0.6), Pose2::new(1.05, 3.02, 0.65), Pose2::new(2.4, 2.2, 2.5)].into_iter().enumerate() {
        let ranges = fx::scan(&world, truth, fx::laser_mount(), 0.01, k as u64);
        let out = localizer.process(&ranges, &fx::GEOMETRY, truth.compose(&Pose2::new(0.06, -0.05, 0.05))).unwrap();
        assert!(out.localized, "scan {k}: {:?}", out.icp);
        assert!(out.pose_in_map.distance_to(&truth) < 0.005 && (out.pose_in_map.theta - truth.theta).abs() < 0.003, "scan {k}: {:?}", out.pose_in_map);
        assert!(out.matched_in_base.len() < out.points_in_base.len(), "scan {k}: the box was filtered");
        assert!(!out.obstacles_in_map.is_empty() && out.obstacles_in_map.iter().all(|&p| near_box(p)), "scan {k}: {:?}", out.obstacles_in_map);
    }
}
