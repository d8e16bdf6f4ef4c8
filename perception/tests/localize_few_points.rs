//! Few-point scans in tracking (issue 13, soak seed 1 run 10): a scan with fewer points than the
//! gate's 50 was refused by tracking whatever it showed, so a global claim of such a scan (the
//! few-point rule) was followed by no pose fix and rt-loop faulted `pose_fix_lost`. Near a
//! known pose the tracker now runs the same rule on its own window (±0.35 m / ±16°): a unique
//! few-point scan is accepted, one with a look-alike inside the window is refused.
//!
//! The scenes are an open 28 m hall (walls out of the 5.6 m range) with small objects: the
//! global few-point test's L-shaped shelf and post, and a ring of 15 posts 24° apart around the
//! robot, which looks the same turned by 24° (a twin inside the window of a guess turned 12°);
//! with one post taken away the ring has no twin.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod global_common;

use global_common::{hall, perception_config, robot_config, scan, shelves, urg};
use perception::global::{GlobalLocalizer, GlobalParams};
use perception::localize::{filtered_points, map_cloud, FewPointProof, LocalizeParams, Localizer, Miss, Rejection, ScanOutcome};
use shared_types::geometry::wrap_angle;
use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

/// Its truth: 4 m from the shelf's corner, looking at it.
const SHELF_TRUTH: Pose2 = Pose2 { x: 8.6, y: 13.2, theta: -2.4 };

/// Centre of the ring of posts.
const RING: (f64, f64) = (14.0, 14.0);
/// Ring radius (m) and the posts' angular step.
const RING_R: f64 = 3.0;
const RING_STEP_DEG: f64 = 24.0;

/// 10 cm posts on the ring, 24° apart, except at the indices in `missing`.
fn ring(missing: &[usize]) -> Vec<(f64, f64, f64, f64)> {
    (0..15)
        .filter(|k| !missing.contains(k))
        .map(|k| {
            let a = (k as f64 * RING_STEP_DEG).to_radians();
            let (x, y) = (RING.0 + RING_R * a.cos(), RING.1 + RING_R * a.sin());
            (x - 0.05, y - 0.05, x + 0.05, y + 0.05)
        })
        .collect()
}

/// The robot with its laser at the ring's centre, heading `deg` (the twin of 7° is 31°: the
/// laser, 0.15 m ahead of `base`, is what must stay put for the scan to repeat).
fn at_ring(deg: f64) -> Pose2 {
    Pose2::new(RING.0, RING.1, deg.to_radians()).compose(&robot_config().laser.base_from_laser().inverse())
}

/// The tracker of `perception run` on `grid`, with the few-point proof or (as before) without.
fn tracker(grid: &OccupancyGrid, proof: bool) -> Localizer {
    let params = LocalizeParams::from(&perception_config());
    let base_from_laser = robot_config().laser.base_from_laser();
    let localizer = Localizer::new(map_cloud(grid).unwrap(), params.clone(), base_from_laser);
    if proof {
        localizer.with_few_point_proof(FewPointProof::new(GlobalLocalizer::new(grid, params, base_from_laser, GlobalParams::default()).unwrap()))
    } else {
        localizer
    }
}

/// The scan's filtered points, checked to be under the gate's 50 and at least the rule's 20.
fn few_points(ranges: &[f64]) -> usize {
    let params = LocalizeParams::from(&perception_config());
    let n = filtered_points(ranges, &urg(), &robot_config().laser.base_from_laser(), &params.filters).unwrap().len();
    assert!((20..params.gate.min_inliers).contains(&n), "the scan has {n} points, not a few-point scan");
    n
}

fn track(grid: &OccupancyGrid, proof: bool, truth: Pose2, guess: Pose2) -> (usize, ScanOutcome) {
    let ranges = scan(grid, truth);
    let n = few_points(&ranges);
    (n, tracker(grid, proof).process(&ranges, &urg(), guess).unwrap())
}

fn assert_accepted(n: usize, outcome: &ScanOutcome, truth: Pose2) {
    assert!(outcome.localized, "{n} points: refused near a known pose: {:?}", outcome.miss);
    let p = outcome.pose_in_map;
    let (d, a) = (p.distance_to(&truth), wrap_angle(p.theta - truth.theta).abs());
    assert!(d <= 0.01 && a <= 0.5f64.to_radians(), "{n} points: accepted {p:?}, truth {truth:?} ({d:.4} m, {a:.4} rad)");
}

fn assert_refused(n: usize, outcome: &ScanOutcome) {
    assert!(!outcome.localized, "{n} points: accepted {:?} though a look-alike lies in the window", outcome.pose_in_map);
    // Refused for lack of evidence: doubtful, never counted toward LOST.
    assert!(outcome.miss.is_some_and(|m| !m.contradicts_map()), "{n} points: refused as {:?}", outcome.miss);
}

#[test]
fn a_unique_few_point_scan_near_the_guess_is_accepted() {
    let grid = hall(&shelves(&[(6.0, 10.0)]));
    let guess = Pose2::new(SHELF_TRUTH.x + 0.08, SHELF_TRUTH.y - 0.05, SHELF_TRUTH.theta + 3f64.to_radians());
    let (n, outcome) = track(&grid, true, SHELF_TRUTH, guess);
    assert_accepted(n, &outcome, SHELF_TRUTH);
}

#[test]
fn without_the_proof_the_gate_refuses_it_for_its_points() {
    // What tracking did before: the same scan refused for too few matched points.
    let grid = hall(&shelves(&[(6.0, 10.0)]));
    let (n, outcome) = track(&grid, false, SHELF_TRUTH, SHELF_TRUTH);
    assert!(!outcome.localized, "{n} points accepted without the proof");
    let too_few = |m: &Miss| matches!(m, Miss::Rejected(Rejection::TooFewPoints { .. }) | Miss::Weak { .. });
    assert!(outcome.miss.as_ref().is_some_and(too_few), "{n} points: refused as {:?}", outcome.miss);
}

#[test]
fn a_ring_without_a_twin_is_accepted() {
    // Post 3 (72°) taken away: turned by 24° the scan would show a post there.
    let grid = hall(&ring(&[3]));
    let (truth, guess) = (at_ring(7.0), at_ring(19.0));
    let (n, outcome) = track(&grid, true, truth, guess);
    assert_accepted(n, &outcome, truth);
}

/// Posts 10 cm square every 0.6 m (12 cells) along y = 18 m across the whole hall: shifted by
/// one period along the row, robot and row give the same scan exactly (the row runs out of
/// range on both sides, and the shift keeps the rasterised grid).
fn row() -> Vec<(f64, f64, f64, f64)> {
    (0..44).map(|k| 1.0 + 0.6 * k as f64).map(|x| (x - 0.05, 17.95, x + 0.05, 18.05)).collect()
}

/// Period of the row (m).
const ROW_PERIOD_M: f64 = 0.6;

#[test]
fn a_few_point_scan_with_a_look_alike_in_the_window_is_refused() {
    let grid = hall(&row());
    // The laser 4.8 m from the row, facing it (its nearest 5.6 m: a few-point scan).
    let truth = Pose2::new(14.03, 13.2, std::f64::consts::FRAC_PI_2).compose(&robot_config().laser.base_from_laser().inverse());
    let twin = Pose2::new(truth.x + ROW_PERIOD_M, truth.y, truth.theta);
    let (a, b) = (scan(&grid, truth), scan(&grid, twin));
    assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-6), "the twin's scan differs: the row is not what the test says");
    // The guess halfway between them: both lie inside the tracker's ±0.35 m, 0.6 m apart
    // (distinct places: beyond the rule's 0.5 m).
    let guess = Pose2::new(truth.x + 0.5 * ROW_PERIOD_M, truth.y, truth.theta);
    let (n, outcome) = track(&grid, true, truth, guess);
    assert_refused(n, &outcome);
    // … and refused for the twin, not for anything else.
    let params = LocalizeParams::from(&perception_config());
    let mut proof = FewPointProof::new(GlobalLocalizer::new(&grid, params.clone(), robot_config().laser.base_from_laser(), GlobalParams::default()).unwrap());
    let why = proof.prove(&a, &urg(), guess, params.window).expect_err("proved");
    assert!(why.starts_with("ambiguous"), "{n} points: refused, but not as ambiguous: {why}");
}
