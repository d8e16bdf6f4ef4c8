//! ICP against the map: known transforms recovered (exact and noisy scans), a different room
//! rejected, a corridor flagged as degenerate; scan-to-scan on the same code.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{filtered_points, icp, map_cloud, Cloud, LocalizeParams, Metric, ScanOdometer};
use shared_types::Pose2;

fn lab_points(truth: Pose2, noise: f64, seed: u64) -> Vec<[f64; 2]> {
    let cfg = fx::perception_config();
    let ranges = fx::scan(&fx::lab(), truth, fx::laser_mount(), noise, seed);
    filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap()
}

fn errors(found: Pose2, truth: Pose2) -> (f64, f64) {
    (found.distance_to(&truth), shared_types::geometry::wrap_angle(found.theta - truth.theta).abs())
}

#[test]
fn recovers_known_transforms_from_exact_scans() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truths = [Pose2::new(0.5, 1.0, 0.785), Pose2::new(2.0, 4.0, 0.0), Pose2::new(1.5, 3.3, -2.0), Pose2::new(2.2, 1.2, 2.8)];
    let offsets = [Pose2::new(0.08, -0.05, 0.07), Pose2::new(-0.1, 0.0, -0.05), Pose2::new(0.0, 0.1, 0.08), Pose2::new(0.06, 0.06, -0.08)];
    for (truth, offset) in truths.iter().zip(&offsets) {
        let points = lab_points(*truth, 0.0, 1);
        let guess = truth.compose(offset);
        let r = icp(&points, &map, guess, &cfg.icp, Metric::default());
        let (dt, dr) = errors(r.pose, *truth);
        assert!(r.accepted && r.converged && !r.degenerate, "{truth:?}: {r:?}");
        assert!(dt < 0.002 && dr < 0.001, "{truth:?}: off by {dt} m, {dr} rad after {} iterations", r.iterations);
        assert!(r.rms_m < 0.005, "{r:?}");
    }
}

#[test]
fn recovers_known_transforms_from_noisy_scans() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truth = Pose2::new(1.8, 1.0, 1.2);
    for seed in 0..5 {
        let points = lab_points(truth, 0.01, seed);
        let guess = truth.compose(&Pose2::new(0.1, -0.08, 0.08));
        let r = icp(&points, &map, guess, &cfg.icp, Metric::default());
        let (dt, dr) = errors(r.pose, truth);
        assert!(r.accepted, "seed {seed}: {r:?}");
        assert!(dt < 0.006 && dr < 0.003, "seed {seed}: off by {dt} m, {dr} rad");
        assert!(r.rms_m > 0.003 && r.rms_m < 0.02, "1 cm noise shows in the RMS: {r:?}");
    }
}

#[test]
fn the_thesis_point_to_point_metric_recovers_a_small_offset() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let truth = Pose2::new(1.0, 1.2, 0.4);
    let points = lab_points(truth, 0.0, 1);
    let mut params = cfg.icp.clone();
    params.max_iterations = 200;
    let r = icp(&points, &map, truth.compose(&Pose2::new(0.05, 0.03, 0.03)), &params, Metric::PointToPoint);
    let (dt, dr) = errors(r.pose, truth);
    assert!(r.converged, "{r:?}");
    assert!(dt < 0.003 && dr < 0.002, "off by {dt} m, {dr} rad: {r:?}");
}

#[test]
fn rejects_a_scan_of_a_different_room() {
    let cfg = fx::perception_config();
    let map = map_cloud(&fx::lab()).unwrap();
    let mut other = fx::room(2.0, 2.0);
    fx::add_box(&mut other, 0.8, 0.8, 1.1, 1.3);
    for (i, truth) in [Pose2::new(0.4, 0.4, 0.3), Pose2::new(1.6, 1.5, 2.0)].into_iter().enumerate() {
        let ranges = fx::scan(&other, truth, fx::laser_mount(), 0.0, 1);
        let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
        for guess in [Pose2::new(1.5, 1.0, 0.3), Pose2::new(1.2, 3.5, 2.0)] {
            let r = icp(&points, &map, guess, &cfg.icp, Metric::default());
            assert!(!r.accepted, "room {i}, guess {guess:?}: {r:?}");
        }
    }
}

#[test]
fn flags_a_featureless_corridor_as_degenerate() {
    let cfg = fx::perception_config();
    let corridor = fx::room(40.0, 2.0);
    let map = map_cloud(&corridor).unwrap();
    let truth = Pose2::new(20.0, 1.0, 0.1);
    let ranges = fx::scan(&corridor, truth, fx::laser_mount(), 0.01, 3);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let r = icp(&points, &map, truth.compose(&Pose2::new(0.2, 0.05, 0.03)), &cfg.icp, Metric::default());
    assert!(r.degenerate, "{r:?}");
    // Across the corridor and in heading it is still pinned.
    assert!((r.pose.y - truth.y).abs() < 0.01 && (r.pose.theta - truth.theta).abs() < 0.005, "{r:?}");
    // The corridor's end in view makes it well-posed again.
    let near_end = Pose2::new(38.0, 1.0, 0.0);
    let ranges = fx::scan(&corridor, near_end, fx::laser_mount(), 0.01, 3);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let r = icp(&points, &map, near_end.compose(&Pose2::new(0.05, 0.05, 0.03)), &cfg.icp, Metric::default());
    assert!(!r.degenerate && r.accepted && r.pose.distance_to(&near_end) < 0.01, "{r:?}");
}

#[test]
fn scan_to_scan_recovers_the_motion_between_two_scans() {
    let cfg = fx::perception_config();
    let lab = fx::lab();
    let params = LocalizeParams::from(&cfg);
    let mut odometer = ScanOdometer::new(params, fx::laser_mount(), Pose2::default());
    let first = Pose2::new(1.0, 1.0, 0.5);
    let motion = Pose2::new(0.08, -0.02, 0.05);
    let step0 = odometer.step(&fx::scan(&lab, first, fx::laser_mount(), 0.01, 1), &fx::GEOMETRY, Pose2::default()).unwrap();
    assert!(step0.icp.is_none() && step0.pose == Pose2::default());
    let second = first.compose(&motion);
    let step1 = odometer.step(&fx::scan(&lab, second, fx::laser_mount(), 0.01, 2), &fx::GEOMETRY, Pose2::default()).unwrap();
    let r = step1.icp.unwrap();
    assert!(r.accepted, "{r:?}");
    let (dt, dr) = errors(step1.motion, motion);
    assert!(dt < 0.01 && dr < 0.005, "off by {dt} m, {dr} rad: {r:?}");
    assert_eq!(step1.pose, step1.motion);
    // A previous-scan cloud is an ordinary target: the same ICP gives the same answer directly.
    let previous = Cloud::new(filtered_points(&fx::scan(&lab, first, fx::laser_mount(), 0.01, 1), &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap(), "previous scan").unwrap();
    let points = filtered_points(&fx::scan(&lab, second, fx::laser_mount(), 0.01, 2), &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    assert_eq!(icp(&points, &previous, Pose2::default(), &cfg.icp, Metric::default()).pose, step1.motion);
}

#[test]
fn localizer_recovers_from_a_guess_0_3_m_and_15_degrees_off() {
    use perception::localize::Localizer;
    let cfg = fx::perception_config();
    let lab = fx::lab();
    let mut localizer = Localizer::new(map_cloud(&lab).unwrap(), LocalizeParams::from(&cfg), fx::laser_mount());
    let truths = [Pose2::new(0.6, 1.2, 0.8), Pose2::new(2.1, 3.9, -0.3), Pose2::new(1.3, 4.4, 2.5), Pose2::new(2.0, 1.6, -2.2)];
    for (k, truth) in truths.into_iter().enumerate() {
        let ranges = fx::scan(&lab, truth, fx::laser_mount(), 0.01, k as u64);
        let direction = k as f64 * 1.7;
        let turn = if k % 2 == 0 { 0.26 } else { -0.26 };
        let guess = Pose2::new(truth.x + 0.3 * direction.cos(), truth.y + 0.3 * direction.sin(), truth.theta + turn);
        localizer.forget_previous();
        let out = localizer.process(&ranges, &fx::GEOMETRY, guess).unwrap();
        let (dt, dr) = errors(out.pose_in_map, truth);
        assert!(out.localized && dt < 0.005 && dr < 0.003, "pose {k}: off by {dt} m, {dr} rad: {:?}", out.icp);
        assert!(out.obstacles_in_map.is_empty(), "pose {k}: the empty lab has no obstacles: {:?}", out.obstacles_in_map);
    }
}
