//! Scan filters and the map cloud on hand-made inputs with known answers (thesis §5, §6 steps 1–4).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{map_edge_points, median_filter, reduction_filter, scan_to_points, Cloud, LocalizeError, ScanGeometry};
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED, UNKNOWN};
use shared_types::Pose2;

fn valid(r: f64) -> bool {
    r >= 0.02
}

#[test]
fn median_removes_a_spike_and_keeps_a_depth_edge() {
    assert_eq!(median_filter(&[1.0, 1.0, 5.0, 1.0, 1.0], 3, valid), vec![1.0; 5]);
    let edge = [1.0, 1.0, 1.0, 3.0, 3.0, 3.0];
    assert_eq!(median_filter(&edge, 5, valid), edge.to_vec());
}

#[test]
fn median_neither_uses_nor_changes_error_codes() {
    // The 0.007 code next to 2.0 must not drag the median down; codes stay as they are.
    let out = median_filter(&[2.0, 0.007, 2.2, 0.0, 2.1], 3, valid);
    assert_eq!(out, vec![2.0, 0.007, 2.2, 0.0, 2.1]);
    let out = median_filter(&[2.0, 2.4, 0.007, 2.2, 2.3], 5, valid);
    assert_eq!(out[1], 2.2, "median of 2.0, 2.4, 2.2 (the code skipped)");
    assert_eq!(out[2], 0.007);
}

#[test]
fn scan_to_points_drops_codes_self_hits_and_far_ranges_and_applies_the_mount() {
    let filters = fx::perception_config().filters;
    let geometry = ScanGeometry { start_angle: 0.0, angle_increment: std::f64::consts::FRAC_PI_2, max_range: 5.6 };
    let mount = Pose2::new(0.15, 0.0, 0.0);
    // beam 0 at 0 rad: 1 m; beam 1 at 90°: code 7; beam 2 at 180°: self-hit 3 cm; beam 3: too far.
    let points = scan_to_points(&[1.0, 0.007, 0.03, 6.0], &geometry, &mount, &filters);
    assert_eq!(points.len(), 1);
    assert!((points[0][0] - 1.15).abs() < 1e-12 && points[0][1].abs() < 1e-12, "{points:?}");
    let turned = Pose2::new(0.0, 0.1, std::f64::consts::FRAC_PI_2);
    let points = scan_to_points(&[2.0], &geometry, &turned, &filters);
    assert!(points[0][0].abs() < 1e-12 && (points[0][1] - 2.1).abs() < 1e-12, "{points:?}");
}

#[test]
fn reduction_averages_runs_within_the_radius() {
    let points = [[0.0, 0.0], [0.01, 0.0], [0.02, 0.0], [0.05, 0.0], [0.06, 0.0], [1.0, 1.0]];
    let out = reduction_filter(&points, 0.02);
    assert_eq!(out.len(), 3);
    assert!((out[0][0] - 0.01).abs() < 1e-12);
    assert!((out[1][0] - 0.055).abs() < 1e-12);
    assert_eq!(out[2], [1.0, 1.0]);
    assert!(reduction_filter(&[], 0.02).is_empty());
}

#[test]
fn map_cloud_sits_on_the_edges_facing_free_space() {
    // 3 × 3 free block around one occupied cell at (1, 1); cells are 0.1 m, origin (1, 2).
    let mut grid = OccupancyGrid::filled(3, 3, 0.1, Pose2::new(1.0, 2.0, 0.0), FREE);
    grid.set(1, 1, OCCUPIED);
    let mut points = map_edge_points(&grid);
    points.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let expected = [[1.1, 2.15], [1.15, 2.1], [1.15, 2.2], [1.2, 2.15]];
    assert_eq!(points.len(), 4);
    for (p, e) in points.iter().zip(&expected) {
        assert!((p[0] - e[0]).abs() < 1e-12 && (p[1] - e[1]).abs() < 1e-12, "{points:?}");
    }
    // An occupied cell bordering only unknown space yields nothing.
    let mut grid = OccupancyGrid::filled(3, 3, 0.1, Pose2::default(), UNKNOWN);
    grid.set(1, 1, OCCUPIED);
    assert!(map_edge_points(&grid).is_empty());
}

#[test]
fn lab_wall_points_lie_on_the_wall_surface() {
    // The south wall's free face is y = 0 exactly (make_lab.py), not the cell centre y = −0.005.
    let points = map_edge_points(&fx::lab());
    let south: Vec<_> = points.iter().filter(|p| p[1].abs() < 0.02 && p[0] > 0.2 && p[0] < 2.3).collect();
    assert!(south.len() > 150, "{}", south.len());
    assert!(south.iter().all(|p| p[1].abs() < 1e-9), "{south:?}");
}

#[test]
fn cloud_rejects_bad_points_and_finds_line_normals() {
    assert_eq!(Cloud::new(vec![], "map").unwrap_err(), LocalizeError::EmptyCloud { what: "map" });
    let err = Cloud::new(vec![[0.0, 0.0], [f64::NAN, 1.0]], "map").unwrap_err();
    assert_eq!(err, LocalizeError::NonFinitePoint { what: "map", index: 1 });
    assert!(err.to_string().contains("index 1"), "{err}");
    let line: Vec<_> = (0..50).map(|i| [i as f64 * 0.01, 0.5 * i as f64 * 0.01]).collect();
    let cloud = Cloud::new(line, "map").unwrap();
    let n = cloud.normals()[25];
    let along = (n[0] * 2.0 + n[1]) / 5f64.sqrt();
    assert!(along.abs() < 1e-9 && (n[0].hypot(n[1]) - 1.0).abs() < 1e-9, "{n:?}");
    // Many coincident points (a scan of one spot) still build and answer.
    let same = Cloud::new(vec![[1.0, 1.0]; 100], "previous scan").unwrap();
    assert_eq!(same.distance([1.0, 2.0]), 1.0);
    assert_eq!(same.normals()[0], [0.0, 1.0], "no direction to find: any unit normal");
    let (index, d2) = cloud.nearest([0.1, 0.2]);
    assert_eq!(cloud.points()[index], cloud.points()[cloud.nearest(cloud.points()[index]).0]);
    assert!(d2 > 0.0);
}
