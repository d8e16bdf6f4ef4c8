//! Global localisation where the depot repeats itself (issue 13): four scans of `sim dataset`
//! 200-pose sets (`tests/data/global_look_alikes_depot.clf`) on which a claim turns on how
//! look-alikes are compared after refinement, not at the search's lattice poses.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod global_common;

use global_common::{geometry, perception_config, robot_config};
use perception::global::{GlobalLocalizer, GlobalParams, NotLocalized};
use perception::localize::LocalizeParams;
use shared_types::carmen::{read_log, scans_with_truth};
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;
use shared_types::Pose2;

fn outcomes() -> Vec<(Pose2, Result<Pose2, NotLocalized>)> {
    let grid = load_map(&global_common::repo().join("maps/nav2-depot.yaml")).unwrap().1;
    let mut global = GlobalLocalizer::new(&grid, LocalizeParams::from(&perception_config()), robot_config().laser.base_from_laser(), GlobalParams::default()).unwrap();
    let log = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/global_look_alikes_depot.clf");
    let scans = scans_with_truth(read_log(&log).unwrap());
    assert_eq!(scans.len(), 4);
    scans.into_iter().map(|(scan, truth)| (truth.unwrap(), global.localize(&scan.ranges, &geometry(&scan)).unwrap().result.map(|fix| fix.pose))).collect()
}

fn within_promise(pose: Pose2, truth: Pose2) -> bool {
    pose.distance_to(&truth) <= 0.05 && wrap_angle(pose.theta - truth.theta).abs() <= 2f64.to_radians()
}

#[test]
fn a_twin_is_refined_beside_the_truth_and_minima_the_beams_tell_apart_are_claimed() {
    let o = outcomes();
    // Seed 17 scan 94: a twin 4.9 m along a shelf row whose beams at its lattice pose (0.982)
    // lead the truth's (0.947) by 3.4 σ. Refining the twin alone claimed it (4.9 m wrong, its
    // own two minima told apart by the beams); refined too, the truth's beams agree as well
    // and its points fit clearly better (the ICP cost), so the truth is claimed.
    let (truth, result) = &o[0];
    let pose = result.as_ref().unwrap_or_else(|why| panic!("seed 17 scan 94: {why}"));
    assert!(within_promise(*pose, *truth), "seed 17 scan 94: claimed {pose:?}, truth {truth:?}");
    // Seed 14 scans 129 and 180: the refinement's starts end in two minima that fit about as
    // well; the beams at one agree clearly better (the truth), and it is claimed.
    for (name, (truth, result)) in ["seed 14 scan 129", "seed 14 scan 180"].iter().zip(&o[1..3]) {
        let pose = result.as_ref().unwrap_or_else(|why| panic!("{name}: {why}"));
        assert!(within_promise(*pose, *truth), "{name}: claimed {pose:?}, truth {truth:?}");
    }
    // Seed 16 scan 196: minima 10 cm apart along a shelf row whose beams differ by 1.5 σ (0.996
    // against 1.000): not told apart, so nothing is claimed.
    let (truth, result) = &o[3];
    assert!(matches!(result, Err(NotLocalized::RefinementInconsistent { .. })), "seed 16 scan 196 (truth {truth:?}): {result:?}");
}
