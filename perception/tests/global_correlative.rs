//! The correlative matcher (issue 13): the pyramid's bound, exactness against a brute force, the
//! windowed and whole-map searches, the exclusion, and bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod global_common;

use global_common::{l_room, rectangle, scan_points};
use perception::correlative::{CellBox, CorrelativeError, CorrelativeMatcher, Exclusion, GridParams, MatchGrid, Pyramid, SearchWindow};
use proptest::prelude::*;
use shared_types::geometry::wrap_angle;
use shared_types::map::{OccupancyGrid, FREE};
use shared_types::Pose2;

fn matcher(grid: &OccupancyGrid, depth: usize) -> CorrelativeMatcher {
    CorrelativeMatcher::new(MatchGrid::from_occupancy(grid, &GridParams::default()).unwrap(), depth)
}

/// Every pyramid cell is exactly the max of its block — so it is never below the score of any
/// pose in the block.
#[test]
fn pyramid_levels_are_block_maxima() {
    let grid = MatchGrid::from_occupancy(&l_room(0.1), &GridParams { resolution_m: 0.1, sigma_m: 0.1 }).unwrap();
    let pyramid = Pyramid::new(&grid, 5);
    for level in 0..pyramid.depth() {
        let w = 1i64 << level;
        for iy in -w..grid.height() as i64 + 1 {
            for ix in -w..grid.width() as i64 + 1 {
                let mut max = 0u8;
                let mut free = false;
                for dy in 0..w {
                    for dx in 0..w {
                        max = max.max(grid.value(ix + dx, iy + dy));
                        free |= grid.is_free(ix + dx, iy + dy);
                    }
                }
                assert_eq!(pyramid.value(level, ix, iy), max, "level {level} cell ({ix}, {iy})");
                assert_eq!(pyramid.any_free(level, ix, iy), free, "level {level} cell ({ix}, {iy})");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    /// The fast sum (linear offsets, one box check) equals the per-point sum of each cell's
    /// value on every level, whether the shifted scan lies inside the stored grid or reaches
    /// over its edge (where the fast path falls back).
    #[test]
    fn offset_sums_equal_per_point_values(
        cells in proptest::collection::vec((-10i32..50, -10i32..40), 1..30),
        ox in -300i64..300, oy in -300i64..300, level in 0usize..6,
    ) {
        let grid = MatchGrid::from_occupancy(&l_room(0.1), &GridParams { resolution_m: 0.1, sigma_m: 0.15 }).unwrap();
        let pyramid = Pyramid::new(&grid, 6);
        let cells: Vec<[i32; 2]> = cells.into_iter().map(|(x, y)| [x, y]).collect();
        let mut offsets = Vec::new();
        pyramid.offsets(&cells, &mut offsets);
        let fast = pyramid.sum_offsets(level, &cells, &offsets, &CellBox::of(&cells), ox, oy);
        let each: u32 = cells.iter().map(|c| u32::from(pyramid.value(level, i64::from(c[0]) + ox, i64::from(c[1]) + oy))).sum();
        prop_assert_eq!(fast, each);
        prop_assert_eq!(pyramid.sum(level, &cells, ox, oy), each);
        // The branch and bound's split: the four children of a block in one pass.
        let half = 1i64 << level;
        let quad = pyramid.sum_quad(level, &cells, &offsets, &CellBox::of(&cells), (ox, oy), half);
        let children = [(0, 0), (half, 0), (0, half), (half, half)].map(|(dx, dy)| pyramid.sum(level, &cells, ox + dx, oy + dy));
        prop_assert_eq!(quad, children);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The bound of a block (one lookup per point at its level) is never below the exact score
    /// of any offset in the block.
    #[test]
    fn block_bound_is_never_below_a_leaf(
        cells in proptest::collection::vec((-20i32..120, -20i32..90), 1..60),
        ox in -30i64..100, oy in -30i64..80, level in 1usize..6,
    ) {
        let grid = MatchGrid::from_occupancy(&l_room(0.1), &GridParams { resolution_m: 0.1, sigma_m: 0.15 }).unwrap();
        let pyramid = Pyramid::new(&grid, 6);
        let cells: Vec<[i32; 2]> = cells.into_iter().map(|(x, y)| [x, y]).collect();
        let bound = pyramid.sum(level, &cells, ox, oy);
        let w = 1i64 << level;
        for dy in 0..w {
            for dx in 0..w {
                let leaf = pyramid.sum(0, &cells, ox + dx, oy + dy);
                prop_assert!(bound >= leaf, "level {} bound {} < leaf ({}, {}) {}", level, bound, dx, dy, leaf);
            }
        }
    }
}

/// Branch and bound returns the lattice maximum, the score a brute force over every pose finds.
#[test]
fn branch_and_bound_equals_brute_force() {
    let map = l_room(0.1);
    let m = CorrelativeMatcher::new(MatchGrid::from_occupancy(&map, &GridParams { resolution_m: 0.1, sigma_m: 0.1 }).unwrap(), 5);
    for (i, truth) in [Pose2::new(1.0, 1.0, 0.3), Pose2::new(6.2, 1.7, -2.0), Pose2::new(2.5, 4.9, 2.9)].into_iter().enumerate() {
        let points = scan_points(&map, truth, 5.6);
        let window = SearchWindow::around(Pose2::new(truth.x + 0.3, truth.y - 0.2, truth.theta + 0.1), 0.8, 0.3);
        let brute = m.brute_force(&points, &window).unwrap().unwrap();
        let (fast, stats) = m.best(&points, &window, 0.0).unwrap();
        let fast = fast.unwrap();
        assert_eq!(fast.score, brute.score, "case {i}: {fast:?} vs brute force {brute:?}");
        assert!(fast.pose.distance_to(&truth) <= 0.15 && wrap_angle(fast.pose.theta - truth.theta).abs() <= 0.05, "case {i}: {fast:?} vs {truth:?}");
        let lattice = stats.headings as f64 * (17.0 * 17.0);
        assert!((stats.scored as f64) < lattice, "case {i}: scored {} of {lattice}: nothing pruned", stats.scored);
    }
}

/// A noiseless scan from a lattice pose is found exactly, over the whole map and every heading
/// (heading 0 is always on the lattice of a whole-map search; a window's centre heading is on its
/// own).
#[test]
fn searches_find_a_lattice_pose_exactly() {
    let map = l_room(0.05);
    let m = matcher(&map, 7);
    let whole = SearchWindow::whole_map(m.grid());
    let truth = Pose2::new(whole.centre.x + 23.0 * 0.05, whole.centre.y - 31.0 * 0.05, 0.0);
    let (best, stats) = m.best(&scan_points(&map, truth, 5.6), &whole, 0.5).unwrap();
    let best = best.expect("a match above 0.5");
    assert!(best.pose.distance_to(&truth) < 1e-9 && best.pose.theta.abs() < 1e-9, "{best:?} vs {truth:?}");
    assert!(best.score > 0.9, "{best:?}");
    assert!(stats.headings > 600, "{stats:?}: the whole circle at 5 cm and ~6 m range");

    let truth = Pose2::new(4.1, 2.05, 2.4);
    let window = SearchWindow::around(Pose2::new(3.6, 2.4, 2.4), 1.0, 0.5);
    let best = m.best(&scan_points(&map, truth, 5.6), &window, 0.5).unwrap().0.unwrap();
    assert!(best.pose.distance_to(&truth) < 1e-9 && wrap_angle(best.pose.theta - truth.theta).abs() < 1e-9, "{best:?} vs {truth:?}");
}

/// The excluded neighbourhood is never returned; in a rectangle the 180° twin scores as well as
/// the truth, in the L-shaped room nothing distinct comes close.
#[test]
fn exclusion_finds_the_twin_of_a_symmetric_room() {
    let rect = rectangle(0.05, 6.0, 3.0);
    let m = matcher(&rect, 7);
    let window = SearchWindow::whole_map(m.grid());
    let truth = Pose2::new(1.5, 1.0, 0.4);
    let points = scan_points(&rect, truth, 5.6);
    let best = m.best(&points, &window, 0.5).unwrap().0.unwrap();
    let exclusion = Exclusion { centre: best.pose, radius_m: 0.5, angle_rad: 0.35 };
    let twin = m.best_excluding(&points, &window, 0.0, &exclusion).unwrap().0.unwrap();
    assert!(!exclusion.contains(&twin.pose), "{twin:?} is inside {exclusion:?}");
    assert!(twin.score >= 0.95 * best.score, "best {best:?}, twin {twin:?}");
    // The twin is the truth turned by π about the room's centre (3, 1.5).
    let mirrored = Pose2::new(6.0 - truth.x, 3.0 - truth.y, wrap_angle(truth.theta + std::f64::consts::PI));
    let near = |p: &Pose2| p.distance_to(&truth).min(p.distance_to(&mirrored)) < 0.15;
    assert!(near(&best.pose) && near(&twin.pose), "best {best:?}, twin {twin:?}");

    let l = l_room(0.05);
    let m = matcher(&l, 7);
    let window = SearchWindow::whole_map(m.grid());
    let points = scan_points(&l, Pose2::new(1.2, 2.2, -0.7), 5.6);
    let best = m.best(&points, &window, 0.5).unwrap().0.unwrap();
    let exclusion = Exclusion { centre: best.pose, radius_m: 0.5, angle_rad: 0.35 };
    let other = m.best_excluding(&points, &window, 0.8 * best.score, &exclusion).unwrap().0;
    assert!(other.is_none(), "best {best:?}, distinct {other:?}");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut empty = OccupancyGrid::filled(100, 100, 0.05, Pose2::default(), FREE);
    assert_eq!(MatchGrid::from_occupancy(&empty, &GridParams::default()), Err(CorrelativeError::NoWalls));
    empty.cells.iter_mut().for_each(|c| *c = -1);
    assert_eq!(MatchGrid::from_occupancy(&empty, &GridParams::default()), Err(CorrelativeError::NoWalls));
    assert!(matches!(MatchGrid::from_occupancy(&l_room(0.05), &GridParams { resolution_m: 0.0, sigma_m: 0.05 }), Err(CorrelativeError::BadParameter { .. })));
    assert!(matches!(MatchGrid::from_parts(3, 3, 0.05, Pose2::default(), vec![1; 8], vec![true; 9]), Err(CorrelativeError::BadGrid { .. })));
    let m = matcher(&l_room(0.05), 4);
    let window = SearchWindow::whole_map(m.grid());
    assert!(matches!(m.best(&[], &window, 0.5), Err(CorrelativeError::BadParameter { .. })));
    assert_eq!(m.best(&[[f64::NAN, 0.0]], &window, 0.5).unwrap_err(), CorrelativeError::NonFinite { what: "scan point" });
    let bad_window = SearchWindow { half_x_m: f64::INFINITY, ..window };
    assert!(matches!(m.best(&[[1.0, 0.0]], &bad_window, 0.5), Err(CorrelativeError::BadParameter { .. })));
}
