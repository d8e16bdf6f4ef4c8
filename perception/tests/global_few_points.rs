//! Few-point scans (issue 13): a scan under `GlobalParams::few_points` filtered points is
//! claimed only with a proof that no distinct place fits it as well: the search's list of
//! distinct places is complete and every one of them stands the widened beam margin behind the
//! claim. In an open hall whose only objects within the lidar's 5.6 m are an L-shaped shelf and a post, the
//! scan sees a few dozen points: with one such shelf the place is unique (where else the points
//! land on walls, the hall's corners, the "no return" beams would have hit a wall) and is
//! claimed; with a second, identical pair far away it is not, and the scan is refused.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod global_common;

use global_common::{hall, perception_config, robot_config, scan, shelves, urg};
use perception::global::{GlobalLocalizer, GlobalParams, NotLocalized};
use perception::localize::{filtered_points, LocalizeParams};
use shared_types::geometry::wrap_angle;
use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

fn localizer(grid: &OccupancyGrid) -> GlobalLocalizer {
    GlobalLocalizer::new(grid, LocalizeParams::from(&perception_config()), robot_config().laser.base_from_laser(), GlobalParams::default()).unwrap()
}

/// The scan's filtered points, checked to be a few-point scan (a test of the rule needs one).
fn few_points(ranges: &[f64]) -> usize {
    let params = LocalizeParams::from(&perception_config());
    let n = filtered_points(ranges, &urg(), &robot_config().laser.base_from_laser(), &params.filters).unwrap().len();
    let g = GlobalParams::default();
    assert!((g.min_points..g.few_points).contains(&n), "the scan has {n} points, not a few-point scan ({}…{})", g.min_points, g.few_points);
    n
}

/// The robot 4 m from the shelf's corner, looking at it, the post 3 m to its right.
const TRUTH: Pose2 = Pose2 { x: 8.6, y: 13.2, theta: -2.4 };

#[test]
fn a_few_point_scan_of_a_unique_place_is_claimed() {
    let grid = hall(&shelves(&[(6.0, 10.0)]));
    let ranges = scan(&grid, TRUTH);
    let n = few_points(&ranges);
    let fix = localizer(&grid).localize(&ranges, &urg()).unwrap().result.unwrap_or_else(|why| panic!("{n} points: {why}"));
    let (d, a) = (fix.pose.distance_to(&TRUTH), wrap_angle(fix.pose.theta - TRUTH.theta).abs());
    assert!(d <= 0.05 && a <= 2f64.to_radians(), "{n} points: claimed {:?}, truth {TRUTH:?} ({d:.3} m, {a:.4} rad)", fix.pose);
}

#[test]
fn a_few_point_scan_with_a_look_alike_is_refused() {
    // The same shelf and post 12 m away along x: the scan from TRUTH + 12 m is the same scan.
    let grid = hall(&shelves(&[(6.0, 10.0), (18.0, 10.0)]));
    let ranges = scan(&grid, TRUTH);
    let n = few_points(&ranges);
    let twin = Pose2::new(TRUTH.x + 12.0, TRUTH.y, TRUTH.theta);
    let twin_ranges = scan(&grid, twin);
    assert!(ranges.iter().zip(&twin_ranges).all(|(a, b)| (a - b).abs() < 0.01), "the twin's scan differs: the test's hall is not what it says");
    match localizer(&grid).localize(&ranges, &urg()).unwrap().result {
        Err(NotLocalized::Ambiguous { best, alternative }) => {
            let near = |p: &Pose2, q: &Pose2| p.distance_to(q) < 0.3 && wrap_angle(p.theta - q.theta).abs() < 0.1;
            let (b, a) = (best.search.pose, alternative.search.pose);
            assert!((near(&b, &TRUTH) && near(&a, &twin)) || (near(&b, &twin) && near(&a, &TRUTH)), "{n} points: ambiguous between {b:?} and {a:?}, not the twins");
        }
        Err(why @ NotLocalized::TooManyPlaces { .. }) => panic!("{n} points: refused, but not for the twin: {why}"),
        other => panic!("{n} points: expected ambiguous, got {other:?}"),
    }
}
