//! The pre-alignment's branch and bound (issue 18, speed), on its coarse and its fine level, must
//! give exactly what scoring every lattice pose gives: same pose, same cost, on the depot (5 cm,
//! ROS-made), the lab at 5 cm and the lab at 1 cm (the fine level's largest lattice, 13 × 13
//! shifts), from guesses near and far, with the default window, a window larger than one root
//! block of the bounds and a window of a single shift.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{filtered_points, map_cloud, DistanceGrid, SearchWindow};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::map::{load_map, OccupancyGrid};
use shared_types::Pose2;

/// A random pose on a free cell of `grid` whose 8 neighbours are free too.
fn free_pose(grid: &OccupancyGrid, rng: &mut StdRng) -> Pose2 {
    loop {
        let (ix, iy) = (rng.random_range(1..grid.width as i64 - 1), rng.random_range(1..grid.height as i64 - 1));
        let free = (-1..=1).all(|i| (-1..=1).all(|j| grid.get(ix + i, iy + j).is_some_and(|v| (0..50).contains(&v))));
        if free {
            let (x, y) = grid.cell_center(ix, iy);
            return Pose2::new(x, y, rng.random_range(-3.1..3.1));
        }
    }
}

/// `n` scans of `map` at random free poses, each aligned from guesses `distance` m and `degrees`
/// off by both searches under `window`; returns how many of the answers landed within 5 cm.
fn same_answers(map: &str, n: u64, distance: f64, degrees: f64, window: SearchWindow) -> usize {
    let grid = load_map(&fx::repo().join(map)).unwrap().1;
    let cloud = map_cloud(&grid).unwrap();
    let field = DistanceGrid::new(&cloud);
    let cfg = fx::perception_config();
    let mut rng = StdRng::seed_from_u64(6);
    let mut near = 0;
    for k in 0..n {
        let truth = free_pose(&grid, &mut rng);
        let ranges = fx::scan(&grid, truth, fx::laser_mount(), 0.01, k);
        let points = filtered_points(&ranges, &fx::GEOMETRY, &fx::laser_mount(), &cfg.filters).unwrap();
        let a = rng.random_range(-3.1..3.1);
        let turn = if k % 2 == 0 { degrees.to_radians() } else { -degrees.to_radians() };
        let guess = Pose2::new(truth.x + distance * f64::cos(a), truth.y + distance * f64::sin(a), truth.theta + turn);
        let fast = field.align(&points, guess, window);
        let slow = field.align_exhaustive(&points, guess, window);
        assert_eq!(fast, slow, "{map} pose {k} ({} points): branch and bound differs from the lattice", points.len());
        near += usize::from(fast.is_some_and(|f| f.pose.distance_to(&truth) < 0.05));
    }
    near
}

#[test]
fn depot_default_window_far_and_near() {
    let far = same_answers("maps/nav2-depot.yaml", 30, 0.3, 15.0, SearchWindow::default());
    let near = same_answers("maps/nav2-depot.yaml", 30, 0.1, 5.0, SearchWindow::default());
    // The answers are the search's, not this test's subject; most must be near the truth so
    // the equality above is about real matches, not about two searches lost the same way.
    assert!(far >= 15 && near >= 15, "only {far} / {near} of 30 aligned within 5 cm");
}

#[test]
fn lab_5cm_default_window() {
    let near = same_answers("maps/lab-5cm.yaml", 30, 0.3, 15.0, SearchWindow::default());
    assert!(near >= 15, "only {near} of 30 aligned within 5 cm");
}

#[test]
fn lab_1cm_default_window() {
    let near = same_answers("maps/lab.yaml", 20, 0.1, 5.0, SearchWindow::default());
    assert!(near >= 10, "only {near} of 20 aligned within 5 cm");
}

#[test]
fn depot_wide_and_single_shift_windows() {
    // ±1 m: 41 × 41 coarse shifts, more than one root block of the pyramid (16 × 16).
    same_answers("maps/nav2-depot.yaml", 8, 0.6, 10.0, SearchWindow { half_xy_m: 1.0, half_theta_rad: 10f64.to_radians() });
    // No translation at all: one lattice shift per turn.
    same_answers("maps/nav2-depot.yaml", 8, 0.0, 3.0, SearchWindow { half_xy_m: 0.0, half_theta_rad: 4f64.to_radians() });
}
