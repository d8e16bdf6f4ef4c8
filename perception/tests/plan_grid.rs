//! Planning on hand-made grids: inflation, optimality of the descent, clearance of the smoothed
//! path, start alignment, goal handling, unreachable goals and the payload capacity.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod plan_common;

use perception::plan::{PlanError, PlanSettings, Planner};
use plan_common::*;
use shared_types::channels::PATH_CAPACITY;
use shared_types::{Pose2, Stamp};

const RES: f64 = 0.1;
const SAFETY: f64 = 0.3;

/// A hand-made room: name, occupied boxes (cells), start, goal (m).
type Case = (&'static str, Vec<(usize, usize, usize, usize)>, (f64, f64), (f64, f64));

fn cases() -> Vec<Case> {
    vec![
        ("wall with a gap at the top", vec![(15, 0, 18, 22)], (0.8, 0.8), (3.2, 0.8)),
        ("two staggered walls", vec![(12, 0, 14, 20), (26, 10, 28, 30)], (0.5, 2.5), (3.5, 0.5)),
        ("boxes", vec![(8, 5, 14, 12), (20, 15, 26, 25), (28, 3, 31, 9), (5, 18, 9, 27)], (0.5, 0.5), (3.6, 2.6)),
        ("open room diagonal", vec![], (0.5, 0.5), (3.4, 2.5)),
        ("slalom", vec![(8, 0, 10, 24), (16, 6, 18, 30), (24, 0, 26, 24), (32, 6, 34, 30)], (0.5, 0.5), (3.8, 2.6)),
    ]
}

fn cell(g: &shared_types::map::OccupancyGrid, p: (f64, f64)) -> (usize, usize) {
    let (ix, iy) = g.cell_of(p.0, p.1);
    (ix as usize, iy as usize)
}

#[test]
fn inflation_matches_brute_force_euclidean_distance() {
    for (name, boxes, _, _) in cases() {
        let g = grid(40, 30, RES, &boxes);
        let mut p = planner(&g, SAFETY);
        p.rebuild_inflation();
        let brute = brute_blocked(&g, SAFETY);
        for iy in 0..g.height {
            for ix in 0..g.width {
                assert_eq!(p.is_blocked(ix, iy), brute[iy * g.width + ix], "{name}: cell ({ix}, {iy})");
            }
        }
    }
}

#[test]
fn descent_is_the_exact_8_connected_optimum_and_the_path_never_touches_the_band() {
    for (name, boxes, start, goal) in cases() {
        let g = grid(40, 30, RES, &boxes);
        let blocked = brute_blocked(&g, SAFETY);
        let optimum = dijkstra(&blocked, g.width, cell(&g, start), cell(&g, goal)).unwrap() * RES;
        let mut p = planner(&g, SAFETY);
        let mut out = empty_path();
        let info = p.plan(Pose2::new(start.0, start.1, 0.0), Pose2::new(goal.0, goal.1, 1.0), 7, Stamp::ZERO, &mut out).unwrap();
        out.check().unwrap();
        assert!((info.cell_path_length_m - optimum).abs() <= 1e-6 * optimum.max(1.0), "{name}: descent {} vs optimum {optimum}", info.cell_path_length_m);
        // The smoothed path is shorter than the cell path (any angle), never longer than 1 % over
        // the optimum, and never shorter than the straight line.
        let smoothed = length(&out);
        let straight = (goal.0 - start.0).hypot(goal.1 - start.1);
        assert!(smoothed <= optimum * 1.01, "{name}: smoothed {smoothed} vs optimum {optimum}");
        assert!(smoothed >= straight - 1e-9, "{name}: {smoothed} shorter than the straight line {straight}");
        assert_never_blocked(&out, &g, &blocked);
        let (first, last) = (out.points[0], out.points[out.len as usize - 1]);
        assert!((first.x - start.0).abs() < 1e-9 && (first.y - start.1).abs() < 1e-9, "{name}: path starts at the start");
        assert!((last.x - goal.0).abs() < 1e-9 && (last.y - goal.1).abs() < 1e-9, "{name}: path ends at the goal");
        assert_eq!(out.theta_end, 1.0);
        assert_eq!(out.plan_id, 7);
        let (dx, dy) = (out.points[1].x - first.x, out.points[1].y - first.y);
        assert!((out.theta_begin - dy.atan2(dx)).abs() < 1e-9, "{name}: θ_begin is the first segment's heading");
    }
}

#[test]
fn smoothing_shortens_the_staircase_but_keeps_clearance_in_a_narrow_gap() {
    // A 0.7 m gap (7 cells) with 0.3 m inflation leaves a 1-cell corridor: the smoothed path
    // must squeeze through it without touching the band.
    let boxes = vec![(18, 0, 20, 13), (18, 20, 20, 30)];
    let g = grid(40, 30, RES, &boxes);
    let blocked = brute_blocked(&g, SAFETY);
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    let info = p.plan(Pose2::new(0.5, 0.5, 0.0), Pose2::new(3.5, 2.5, 0.0), 1, Stamp::ZERO, &mut out).unwrap();
    assert_never_blocked(&out, &g, &blocked);
    assert!(length(&out) < info.cell_path_length_m - 0.05, "smoothing should cut the staircase: {} vs {}", length(&out), info.cell_path_length_m);
    // Every point stays at least the safety distance from every obstacle cell centre.
    for pt in out.valid_points() {
        let (ix, iy) = g.cell_of(pt.x, pt.y);
        assert!(!blocked[iy as usize * g.width + ix as usize]);
    }
}

#[test]
fn unreachable_goal_is_reported_and_the_old_path_is_kept() {
    let g = grid(40, 30, RES, &[(18, 0, 21, 30)]);
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    // A valid plan first, on the left side, to see it survive the failure.
    p.plan(Pose2::new(0.5, 0.5, 0.0), Pose2::new(1.0, 2.0, 0.0), 3, Stamp::ZERO, &mut out).unwrap();
    let before = out.clone();
    let err = p.plan(Pose2::new(0.5, 0.5, 0.0), Pose2::new(3.5, 2.5, 0.0), 4, Stamp::ZERO, &mut out).unwrap_err();
    assert_eq!(err, PlanError::NoPath);
    assert!(err.to_string().contains("no path"), "{err}");
    assert_eq!(*out, *before);
}

#[test]
fn goal_off_map_in_obstacle_and_in_band() {
    let g = grid(40, 30, RES, &[(18, 0, 21, 20)]);
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    let start = Pose2::new(0.5, 0.5, 0.0);
    let e = p.plan(start, Pose2::new(4.5, 1.0, 0.0), 1, Stamp::ZERO, &mut out).unwrap_err();
    assert!(matches!(e, PlanError::GoalOffMap { .. }) && e.to_string().contains("(4.500, 1.000)"), "{e}");
    let e = p.plan(start, Pose2::new(1.95, 1.0, 0.0), 1, Stamp::ZERO, &mut out).unwrap_err();
    assert!(matches!(e, PlanError::GoalInObstacle { .. }), "{e}");
    assert_eq!(out.len, 0, "no payload written on error");
    // One cell into the band (clearance 0.2 m < 0.3 m): moved ≤ tolerance (0.2 m) to a free cell.
    let info = p.plan(start, Pose2::new(1.65, 1.0, 0.0), 1, Stamp::ZERO, &mut out).unwrap();
    assert!(info.goal_moved_m > 0.0 && info.goal_moved_m <= 0.2 + 1e-9, "moved {}", info.goal_moved_m);
    let end = out.points[out.len as usize - 1];
    let (ix, iy) = g.cell_of(end.x, end.y);
    assert!(!brute_blocked(&g, SAFETY)[iy as usize * g.width + ix as usize]);
    assert_eq!((out.goal.x, out.goal.y), (end.x, end.y), "the payload's goal is where the path ends");
    // Right at the wall, with a tighter tolerance: no free cell near enough.
    let (mut c, track) = repo_config();
    c.safety_distance_m = SAFETY;
    c.goal_tolerance_m = 0.1;
    let mut tight = Planner::new(&g, PlanSettings::new(&c, track).unwrap()).unwrap();
    let e = tight.plan(start, Pose2::new(1.75, 1.0, 0.0), 1, Stamp::ZERO, &mut out).unwrap_err();
    assert!(matches!(e, PlanError::GoalBlocked { .. }) && e.to_string().contains("tolerance"), "{e}");
}

#[test]
fn start_in_the_band_is_aligned_to_the_nearest_free_cell() {
    let g = grid(40, 30, RES, &[(18, 0, 21, 20)]);
    let blocked = brute_blocked(&g, SAFETY);
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    let start = (1.65, 1.05); // cell (16, 10): 2 cells from the wall, inside the 3-cell band
    let info = p.plan(Pose2::new(start.0, start.1, 0.0), Pose2::new(3.5, 0.5, 0.0), 1, Stamp::ZERO, &mut out).unwrap();
    assert!(info.start_moved_m > 0.0);
    let first = out.points[0];
    let (fx, fy) = g.cell_of(first.x, first.y);
    assert!(!blocked[fy as usize * g.width + fx as usize], "aligned start is free");
    // No free cell is nearer to the start cell than the chosen one.
    let (sx, sy) = (16i64, 10i64);
    let chosen = (((fx - sx).pow(2) + (fy - sy).pow(2)) as f64).sqrt();
    for iy in 0..g.height as i64 {
        for ix in 0..g.width as i64 {
            if !blocked[iy as usize * g.width + ix as usize] {
                assert!((((ix - sx).pow(2) + (iy - sy).pow(2)) as f64).sqrt() >= chosen - 1e-9, "({ix}, {iy}) is nearer");
            }
        }
    }
    assert!((info.start_moved_m - chosen * RES).abs() < 1e-9);
    assert_never_blocked(&out, &g, &blocked);
    // Start off the map.
    let e = p.plan(Pose2::new(-0.5, 1.0, 0.0), Pose2::new(3.5, 0.5, 0.0), 1, Stamp::ZERO, &mut out).unwrap_err();
    assert!(matches!(e, PlanError::StartOffMap { .. }), "{e}");
}

#[test]
fn a_path_longer_than_the_capacity_is_resampled_not_truncated() {
    // 60 m × 0.6 m corridor at 1 cm: a 59 m path does not fit 5002 points at 1 cm spacing.
    let g = grid(6000, 60, 0.01, &[]);
    let mut p = planner(&g, 0.1);
    let mut out = empty_path();
    let (start, goal) = ((0.5, 0.3), (59.5, 0.3));
    p.plan(Pose2::new(start.0, start.1, 0.0), Pose2::new(goal.0, goal.1, 0.0), 1, Stamp::ZERO, &mut out).unwrap();
    out.check().unwrap();
    assert!(out.len as usize <= PATH_CAPACITY && out.len as usize > PATH_CAPACITY - 10, "len {}", out.len);
    let last = out.points[out.len as usize - 1];
    assert!((last.x - goal.0).abs() < 1e-9 && (last.y - goal.1).abs() < 1e-9, "ends at the goal");
    let spacing = 59.0 / (PATH_CAPACITY - 1) as f64;
    for w in out.valid_points().windows(2) {
        let d = (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
        assert!(d <= spacing * 1.01, "segment {d} m");
    }
}

#[test]
fn the_field_is_reused_for_a_second_start_until_the_map_changes() {
    let g = grid(40, 30, RES, &[(15, 0, 18, 22)]);
    let blocked = brute_blocked(&g, SAFETY);
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    let goal = Pose2::new(3.2, 0.8, 0.0);
    p.plan(Pose2::new(0.8, 0.8, 0.0), goal, 1, Stamp::ZERO, &mut out).unwrap();
    let settled = p.settled_cells();
    // A second start from the same field: still optimal.
    let info = p.plan(Pose2::new(0.5, 2.5, 0.0), goal, 2, Stamp::ZERO, &mut out).unwrap();
    let optimum = dijkstra(&blocked, g.width, (5, 25), cell(&g, (3.2, 0.8))).unwrap() * RES;
    assert!((info.cell_path_length_m - optimum).abs() < 1e-6);
    assert!(p.settled_cells() >= settled, "the expansion resumed instead of restarting");
    // The overlay changes the map: the field restarts and the new path avoids the new obstacle.
    let w = g.width;
    let wall: Vec<usize> = (0..30).map(|iy| iy * w + 10).collect();
    p.set_overlay(&wall);
    assert_eq!(p.plan(Pose2::new(0.5, 2.5, 0.0), goal, 3, Stamp::ZERO, &mut out).unwrap_err(), PlanError::NoPath);
}

#[test]
fn incremental_inflation_after_overlay_changes_equals_a_full_rebuild() {
    let g = grid(60, 50, RES, &[(15, 0, 18, 22), (30, 30, 40, 33)]);
    let cap_m = SAFETY + 0.3; // safety + slow_clearance_m of the repo config: exact up to here
    let mut incremental = planner(&g, SAFETY);
    incremental.rebuild_inflation();
    let w = g.width;
    let steps: Vec<Vec<usize>> = vec![
        vec![10 * w + 40, 10 * w + 41, 11 * w + 40],
        vec![10 * w + 40, 45 * w + 5],
        vec![],
        (0..50).map(|iy| iy * w + 25).collect(),
        vec![2 * w + 2, 47 * w + 57],
    ];
    for (k, overlay) in steps.iter().enumerate() {
        incremental.set_overlay(overlay);
        incremental.update_inflation();
        let mut full = planner(&g, SAFETY);
        full.set_overlay(overlay);
        full.rebuild_inflation();
        for iy in 0..g.height {
            for ix in 0..g.width {
                assert_eq!(incremental.is_blocked(ix, iy), full.is_blocked(ix, iy), "step {k}: cell ({ix}, {iy})");
                let (a, b) = (incremental.clearance_m(ix, iy), full.clearance_m(ix, iy));
                assert!(a == b || (a > cap_m && b > cap_m), "step {k}: clearance ({ix}, {iy}) {a} vs {b}");
            }
        }
    }
}

#[test]
fn unknown_cells_block_by_default_and_are_crossed_when_configured_free() {
    use shared_types::config::perception::UnknownCells;
    use shared_types::map::UNKNOWN;
    // A band of unknown cells across the room but for a gap at the top.
    let mut g = grid(40, 30, RES, &[]);
    for iy in 0..24 {
        for ix in 18..21 {
            g.set(ix, iy, UNKNOWN);
        }
    }
    let (start, goal) = (Pose2::new(0.5, 0.5, 0.0), Pose2::new(3.5, 0.5, 0.0));
    let mut out = empty_path();
    let mut p = planner(&g, SAFETY);
    let around = p.plan(start, goal, 1, Stamp::ZERO, &mut out).unwrap();
    assert!(around.cell_path_length_m > 4.0, "unknown as obstacle: goes round, {}", around.cell_path_length_m);
    let (mut c, track) = repo_config();
    c.safety_distance_m = SAFETY;
    c.unknown_cells = UnknownCells::Free;
    let mut free = Planner::new(&g, PlanSettings::new(&c, track).unwrap()).unwrap();
    let through = free.plan(start, goal, 1, Stamp::ZERO, &mut out).unwrap();
    assert!((through.cell_path_length_m - 3.0).abs() < 1e-6, "unknown as free: straight through, {}", through.cell_path_length_m);
    // The map edge counts as unknown: with unknown free, the border row is the only limit.
    free.rebuild_inflation();
    assert!(!free.is_blocked(1, 1) && p.is_blocked(1, 1));
}

#[test]
fn a_rotated_map_origin_rotates_the_path_and_its_headings() {
    let boxes = vec![(15, 0, 18, 22)];
    let straight = grid(40, 30, RES, &boxes);
    let mut rotated = straight.clone();
    rotated.origin = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    let to_rotated = |x: f64, y: f64| rotated.origin.transform_point(x, y);
    let (s, g) = ((0.8, 0.8), (3.2, 0.8));
    let mut a = empty_path();
    let mut b = empty_path();
    planner(&straight, SAFETY).plan(Pose2::new(s.0, s.1, 0.0), Pose2::new(g.0, g.1, 0.3), 1, Stamp::ZERO, &mut a).unwrap();
    let (rs, rg) = (to_rotated(s.0, s.1), to_rotated(g.0, g.1));
    planner(&rotated, SAFETY).plan(Pose2::new(rs.0, rs.1, 0.0), Pose2::new(rg.0, rg.1, 0.3), 1, Stamp::ZERO, &mut b).unwrap();
    assert_eq!(a.len, b.len);
    for (pa, pb) in a.valid_points().iter().zip(b.valid_points()) {
        let (x, y) = to_rotated(pa.x, pa.y);
        assert!((x - pb.x).abs() < 1e-9 && (y - pb.y).abs() < 1e-9 && (pa.t - pb.t).abs() < 1e-9);
    }
    let turned = shared_types::geometry::wrap_angle(a.theta_begin + std::f64::consts::FRAC_PI_2);
    assert!((turned - b.theta_begin).abs() < 1e-9, "θ_begin {} vs {}", a.theta_begin, b.theta_begin);
    assert_eq!(b.theta_end, 0.3);
}
