//! Global localisation from one scan (issue 13) on simulated URG scans of the real maps in
//! `maps/`: a claim is right, a symmetric place is refused as ambiguous, bad input says why.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod global_common;

use global_common::{dataset, geometry, perception_config, raycast, rectangle, robot_config};
use perception::correlative::CorrelativeError;
use perception::global::{GlobalError, GlobalLocalizer, GlobalParams, NotLocalized};
use perception::localize::{LocalizeParams, ScanGeometry};
use shared_types::geometry::wrap_angle;
use shared_types::map::{load_map, OccupancyGrid, FREE};
use shared_types::Pose2;

fn localizer(map: &OccupancyGrid) -> GlobalLocalizer {
    GlobalLocalizer::new(map, LocalizeParams::from(&perception_config()), robot_config().laser.base_from_laser(), GlobalParams::default()).unwrap()
}

fn map(name: &str) -> OccupancyGrid {
    load_map(&global_common::repo().join(name)).unwrap().1
}

/// On the 30 m × 15 m Nav2 depot (5 cm), most random poses are claimed, and every claim is
/// within 5 cm and 2° of the truth.
#[test]
fn depot_claims_are_right() {
    let grid = map("maps/nav2-depot.yaml");
    let mut global = localizer(&grid);
    let (mut claimed, mut refused) = (0, Vec::new());
    let samples = dataset("maps/nav2-depot.yaml", 8, 3);
    for (i, (truth, scan)) in samples.iter().enumerate() {
        match global.localize(&scan.ranges, &geometry(scan)).unwrap().result {
            Ok(fix) => {
                claimed += 1;
                let (d, a) = (fix.pose.distance_to(truth), wrap_angle(fix.pose.theta - truth.theta).abs());
                assert!(d <= 0.05 && a <= 2f64.to_radians(), "scan {i}: claimed {:?}, truth {truth:?} ({d:.3} m, {a:.3} rad)", fix.pose);
            }
            Err(why) => refused.push(format!("scan {i}: {why}")),
        }
    }
    assert!(claimed >= 2, "only {claimed} of {} claimed: {refused:#?}", samples.len());
}

/// In the lab (a near-symmetric room), every claim is right; an ambiguity names a distinct
/// alternative.
#[test]
fn lab_never_claims_a_wrong_pose() {
    let grid = map("maps/lab.yaml");
    let mut global = localizer(&grid);
    let samples = dataset("maps/lab.yaml", 6, 5);
    let (mut claimed, mut refused) = (0, Vec::new());
    for (i, (truth, scan)) in samples.iter().enumerate() {
        match global.localize(&scan.ranges, &geometry(scan)).unwrap().result {
            Ok(fix) => {
                claimed += 1;
                let (d, a) = (fix.pose.distance_to(truth), wrap_angle(fix.pose.theta - truth.theta).abs());
                assert!(d <= 0.05 && a <= 2f64.to_radians(), "scan {i}: claimed {:?}, truth {truth:?}", fix.pose);
            }
            Err(NotLocalized::Ambiguous { best, alternative }) => {
                let (b, a) = (best.search.pose, alternative.search.pose);
                assert!(b.distance_to(&a) > 0.5 || wrap_angle(b.theta - a.theta).abs() > 0.3, "scan {i}: {best:?} and {alternative:?} are neighbours");
            }
            Err(other) => refused.push(format!("scan {i}: {other}")),
        }
    }
    assert!(claimed >= 1, "nothing claimed in the lab: {refused:#?}");
}

/// A scan with almost no valid beams and a map with no walls: "cannot localise" with the reason.
#[test]
fn bad_input_cannot_localise_with_a_reason() {
    let grid = map("maps/nav2-depot.yaml");
    let mut global = localizer(&grid);
    let (_, scan) = dataset("maps/nav2-depot.yaml", 1, 9).remove(0);
    let mut ranges = vec![0.0; scan.ranges.len()];
    ranges[100..110].copy_from_slice(&scan.ranges[100..110]);
    let outcome = global.localize(&ranges, &geometry(&scan)).unwrap();
    let why = outcome.result.unwrap_err();
    // Under the floor of `min_points` no claim is tried (a few-point scan above it needs a proof,
    // `global_few_points.rs`).
    let needed = GlobalParams::default().min_points;
    assert!(matches!(why, NotLocalized::TooFewPoints { needed: n, .. } if n == needed), "{why:?}");
    assert!(why.to_string().starts_with("cannot localise: the scan has"), "{why}");

    let mut bad = scan.clone();
    bad.angle_increment = f64::NAN;
    assert!(matches!(global.localize(&bad.ranges, &geometry(&bad)), Err(GlobalError::Localize(_))));

    let empty = OccupancyGrid::filled(200, 200, 0.05, Pose2::default(), FREE);
    let err = GlobalLocalizer::new(&empty, LocalizeParams::from(&perception_config()), Pose2::default(), GlobalParams::default()).unwrap_err();
    assert_eq!(err, GlobalError::Map(CorrelativeError::NoWalls));
    assert!(err.to_string().contains("cannot localise on this map: the map has no walls"), "{err}");

    let params = GlobalParams { min_agreement: 1.5, ..GlobalParams::default() };
    let err = GlobalLocalizer::new(&grid, LocalizeParams::from(&perception_config()), Pose2::default(), params).unwrap_err();
    assert!(err.to_string().contains("min_agreement"), "{err}");
}

/// A scan of a room that is not on the map fits nowhere: no claim.
#[test]
fn a_scan_from_another_map_is_not_claimed() {
    let grid = map("maps/nav2-depot.yaml");
    let mut global = localizer(&grid);
    for (i, (_, scan)) in dataset("maps/lab.yaml", 3, 21).iter().enumerate() {
        let result = global.localize(&scan.ranges, &geometry(scan)).unwrap().result;
        assert!(result.is_err(), "lab scan {i} claimed on the depot: {result:?}");
    }
}

/// A walled rectangle looks the same turned by 180° about its centre: both places refine and pass
/// the gate with the same residuals, so neither the beams nor the ICP cost tell them apart and the
/// scan is ambiguous, never claimed (the cost comparison only resolves look-alikes that fit worse).
#[test]
fn a_rotationally_symmetric_room_is_ambiguous() {
    let (w, h) = (6.0, 4.0);
    let grid = rectangle(0.05, w, h);
    let mut global = localizer(&grid);
    let base_from_laser = robot_config().laser.base_from_laser();
    let geometry = ScanGeometry { start_angle: -120f64.to_radians(), angle_increment: 240f64.to_radians() / 681.0, max_range: 5.6 };
    for truth in [Pose2::new(1.6, 1.3, 0.4), Pose2::new(4.2, 2.9, -2.0)] {
        let laser = truth.compose(&base_from_laser);
        let ranges: Vec<f64> = (0..682).map(|i| raycast(&grid, laser.x, laser.y, laser.theta + geometry.angle(i), 5.6).unwrap_or(0.0)).collect();
        let twin = Pose2::new(w - truth.x, h - truth.y, wrap_angle(truth.theta + std::f64::consts::PI));
        let near = |p: &Pose2, q: &Pose2| p.distance_to(q) < 0.2 && wrap_angle(p.theta - q.theta).abs() < 0.1;
        match global.localize(&ranges, &geometry).unwrap().result {
            Err(NotLocalized::Ambiguous { best, alternative }) => {
                let (b, a) = (best.search.pose, alternative.search.pose);
                assert!((near(&b, &truth) && near(&a, &twin)) || (near(&b, &twin) && near(&a, &truth)), "{truth:?}: ambiguous between {b:?} and {a:?}, not the twins");
            }
            other => panic!("{truth:?} (twin {twin:?}): expected ambiguous, got {other:?}"),
        }
    }
}

/// The search's lattice pose can lie more than a cell and half an angle step off the truth; on the
/// depot's shelves the ICP from there and from a cell off each way settles a wall cell off (6–11
/// cm, rejected by the gate). The lattice around the match scored on the exact distance field
/// gives a start in the truth's basin (`global/basin.rs`): these two scans of `sim dataset
/// --seed 11` (its scans 34 and 179) were refused before and are claimed within 5 cm and 2° now.
#[test]
fn a_search_pose_a_cell_off_still_refines_to_the_truth() {
    let grid = map("maps/nav2-depot.yaml");
    let mut global = localizer(&grid);
    let samples = dataset("maps/nav2-depot.yaml", 180, 11);
    for (i, expected) in [(34, Pose2::new(0.74, 10.12, 176.5f64.to_radians())), (179, Pose2::new(13.70, 1.79, 169.0f64.to_radians()))] {
        let (truth, scan) = &samples[i];
        assert!(truth.distance_to(&expected) < 0.01 && wrap_angle(truth.theta - expected.theta).abs() < 0.01, "scan {i}: the dataset's pose {truth:?} is not the one this test was written for");
        let fix = global.localize(&scan.ranges, &geometry(scan)).unwrap().result.unwrap_or_else(|why| panic!("scan {i}: {why}"));
        let (d, a) = (fix.pose.distance_to(truth), wrap_angle(fix.pose.theta - truth.theta).abs());
        assert!(d <= 0.05 && a <= 2f64.to_radians(), "scan {i}: claimed {:?}, truth {truth:?} ({d:.3} m, {a:.3} rad)", fix.pose);
        // The search's own pose was too far off for the old starts: more than a cell (5 cm).
        assert!(fix.search.pose.distance_to(truth) > 0.05, "scan {i}: the search pose {:?} is already within a cell of the truth", fix.search.pose);
    }
}
