//! Localisation on coarse real grids (issue 18): the Nav2 depot map (5 cm, made by ROS tools) and
//! a 5 cm copy of the lab (`maps/lab-5cm.yaml`, made by `maps/downsample.py`). Scans are cast
//! exactly against the grid the world is made of; the matcher must land sub-cell where it
//! accepts, and reject (never accept) what it cannot pin down.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{filtered_points, map_cloud, refine, Gate, LocalizeParams, Localizer, Rejection};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::geometry::wrap_angle;
use shared_types::map::{load_map, OccupancyGrid};
use shared_types::Pose2;

fn depot() -> OccupancyGrid {
    load_map(&fx::repo().join("maps/nav2-depot.yaml")).unwrap().1
}

fn errors(found: Pose2, truth: Pose2) -> (f64, f64) {
    (found.distance_to(&truth), wrap_angle(found.theta - truth.theta).abs())
}

/// A random pose whose cell and its 8 neighbours (±20 cm) are free, inside the depot's walls.
fn free_pose(grid: &OccupancyGrid, rng: &mut StdRng) -> Pose2 {
    loop {
        let (x, y) = (rng.random_range(1.0..29.0), rng.random_range(1.0..14.0));
        let free = (-4..=4).all(|i| (-4..=4).all(|j| {
            let (ix, iy) = grid.cell_of(x + 0.05 * f64::from(i), y + 0.05 * f64::from(j));
            grid.get(ix, iy).is_some_and(|v| (0..50).contains(&v))
        }));
        if free {
            return Pose2::new(x, y, rng.random_range(-3.1..3.1));
        }
    }
}

/// Scans at random depot poses from guesses 10 cm and 5° off: every accepted one is within 2 cm
/// and 1°, none beyond 5 cm, and at least 60 % are accepted.
#[test]
fn depot_matches_are_sub_cell_or_rejected() {
    let grid = depot();
    let cfg = fx::perception_config();
    let mut localizer = Localizer::new(map_cloud(&grid).unwrap(), LocalizeParams::from(&cfg), fx::laser_mount());
    let mut rng = StdRng::seed_from_u64(18);
    let (mut accepted, mut within, mut errors_m) = (0, 0, Vec::new());
    let n = 40;
    for k in 0..n {
        let truth = free_pose(&grid, &mut rng);
        let ranges = fx::scan(&grid, truth, fx::laser_mount(), 0.01, k);
        let a = rng.random_range(-3.1..3.1);
        let turn = if k % 2 == 0 { 5f64.to_radians() } else { -5f64.to_radians() };
        let guess = Pose2::new(truth.x + 0.1 * f64::cos(a), truth.y + 0.1 * f64::sin(a), truth.theta + turn);
        localizer.forget_previous();
        let out = localizer.process(&ranges, &fx::GEOMETRY, guess).unwrap();
        if !out.localized {
            eprintln!("pose {k}: rejected: {:?}", out.refined.map(|m| m.rejection));
            continue;
        }
        accepted += 1;
        let (dt, dr) = errors(out.pose_in_map, truth);
        assert!(dt <= 0.05, "pose {k} {truth:?}: accepted {dt:.3} m off: {:?}", out.refined);
        within += usize::from(dt <= 0.02 && dr <= 1f64.to_radians());
        errors_m.push(dt);
    }
    errors_m.sort_by(f64::total_cmp);
    let median = errors_m.get(errors_m.len() / 2).copied().unwrap_or(f64::NAN);
    // Issue 18's target is ≥ 90 % accepted; measured 36 of 40 with the pre-alignment (25 of 40
    // without it; the 4 rejected have fewer than 50 matched points or leave the scan unexplained).
    // The floor keeps that from getting worse; the safety properties below are the hard part.
    assert!(accepted * 100 >= n as usize * 85, "only {accepted} of {n} accepted");
    assert_eq!(within, accepted, "accepted scans beyond 2 cm / 1°");
    assert!(median < 0.005, "median error {median:.4} m on the 5 cm grid");
}

/// The lab at 5 cm (the world stays the 1 cm lab): the walls are snapped to 5 cm cells, so the
/// match is judged against the truth with the half-cell the map itself is off.
#[test]
fn lab_at_5_cm_localises_from_the_1_cm_world() {
    let world = fx::lab();
    let coarse = load_map(&fx::repo().join("maps/lab-5cm.yaml")).unwrap().1;
    assert_eq!(coarse.resolution, 0.05);
    let cfg = fx::perception_config();
    let mut localizer = Localizer::new(map_cloud(&coarse).unwrap(), LocalizeParams::from(&cfg), fx::laser_mount());
    let truths = [Pose2::new(0.5, 1.0, 0.785), Pose2::new(2.0, 4.0, 0.0), Pose2::new(1.5, 3.3, -2.0), Pose2::new(2.2, 1.2, 2.8), Pose2::new(0.8, 3.4, 1.0)];
    let mut accepted = 0;
    for (k, truth) in truths.into_iter().enumerate() {
        let ranges = fx::scan(&world, truth, fx::laser_mount(), 0.01, k as u64);
        let guess = truth.compose(&Pose2::new(0.07, -0.07, 0.08));
        localizer.forget_previous();
        let out = localizer.process(&ranges, &fx::GEOMETRY, guess).unwrap();
        if out.localized {
            accepted += 1;
            let (dt, dr) = errors(out.pose_in_map, truth);
            assert!(dt < 0.02 && dr < 1f64.to_radians(), "pose {k}: off by {dt} m, {dr} rad: {:?}", out.refined);
        }
    }
    assert!(accepted >= 4, "only {accepted} of 5 accepted");
}

/// A corridor pins nothing along its length: the gate rejects it, though ICP converges.
#[test]
fn refine_rejects_a_corridor_and_a_scan_of_another_room() {
    let cfg = fx::perception_config();
    let gate = Gate::from_icp(&cfg.icp);
    let corridor = fx::room(40.0, 2.0);
    let map = map_cloud(&corridor).unwrap();
    let truth = Pose2::new(20.0, 1.0, 0.1);
    let ranges = fx::scan(&corridor, truth, fx::laser_mount(), 0.01, 3);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let m = refine(&map, &points, truth.compose(&Pose2::new(0.2, 0.05, 0.03)), &cfg.icp, Default::default(), &gate);
    assert!(m.icp.converged, "{m:?}");
    assert!(matches!(m.rejection, Some(Rejection::Degenerate { .. } | Rejection::Uncertain { .. })), "{m:?}");

    // The depot seen from a room that is not in it: whatever ICP finds is not accepted.
    let depot_grid = depot();
    let depot = map_cloud(&depot_grid).unwrap();
    let mut other = fx::room(3.0, 2.5);
    fx::add_box(&mut other, 1.0, 0.8, 1.3, 1.4);
    let ranges = fx::scan(&other, Pose2::new(0.7, 0.6, 0.4), fx::laser_mount(), 0.01, 4);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..10 {
        let guess = free_pose(&depot_grid, &mut rng);
        let m = refine(&depot, &points, guess, &cfg.icp, Default::default(), &gate);
        assert!(!m.accepted(), "a foreign room accepted at {:?}: {m:?}", m.pose);
    }
}

/// Too few points (a scan that sees one corner) are rejected, whatever the fit.
#[test]
fn refine_rejects_too_few_points() {
    let cfg = fx::perception_config();
    let gate = Gate::from_icp(&cfg.icp);
    let grid = fx::lab();
    let map = map_cloud(&grid).unwrap();
    let truth = Pose2::new(0.5, 1.0, 0.785);
    let ranges = fx::scan(&grid, truth, fx::laser_mount(), 0.01, 1);
    let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
    let few: Vec<[f64; 2]> = points.iter().copied().step_by(points.len() / 30).collect();
    let m = refine(&map, &few, truth.compose(&Pose2::new(0.03, 0.0, 0.01)), &cfg.icp, Default::default(), &gate);
    assert!(matches!(m.rejection, Some(Rejection::TooFewPoints { .. })), "{} points: {m:?}", few.len());
    let m = refine(&map, &points, truth.compose(&Pose2::new(0.03, 0.0, 0.01)), &cfg.icp, Default::default(), &gate);
    assert!(m.accepted() && errors(m.pose, truth).0 < 0.003, "{} points: {m:?}", points.len());
}
