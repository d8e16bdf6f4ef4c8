//! The thesis run on `maps/lab` (1 cm, safety 0.43 m): start (0.5, 1.0) → goal (2.0, 4.0).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod plan_common;

use plan_common::*;
use shared_types::map::{load_map, OccupancyGrid, FREE};
use shared_types::{Pose2, Stamp};

const SAFETY: f64 = 0.43;

fn lab() -> OccupancyGrid {
    load_map(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/lab.yaml")).unwrap().1
}

/// Brute-force clearance of the point's cell: the nearest non-free cell centre within a window
/// (the map outside the grid counts as unknown, i.e. an obstacle).
fn brute_clearance(g: &OccupancyGrid, x: f64, y: f64) -> f64 {
    let (cx, cy) = g.cell_of(x, y);
    let r = (SAFETY / g.resolution).ceil() as i64 + 2;
    let mut best = f64::INFINITY;
    for iy in cy - r..=cy + r {
        for ix in cx - r..=cx + r {
            if g.get(ix, iy) != Some(FREE) {
                best = best.min((((ix - cx).pow(2) + (iy - cy).pow(2)) as f64).sqrt() * g.resolution);
            }
        }
    }
    best
}

#[test]
fn the_thesis_path_exists_is_non_trivial_and_keeps_the_safety_distance() {
    let g = lab();
    let mut p = planner(&g, SAFETY);
    let mut out = empty_path();
    let (start, goal) = ((0.5, 1.0), (2.0, 4.0));
    let info = p.plan(Pose2::new(start.0, start.1, 0.0), Pose2::new(goal.0, goal.1, std::f64::consts::FRAC_PI_2), 1, Stamp::ZERO, &mut out).unwrap();
    out.check().unwrap();
    // Non-trivial: the straight line crosses the inflated table, the path goes around it.
    let straight = (goal.0 - start.0).hypot(goal.1 - start.1);
    let crosses = (0..=100).any(|k| {
        let u = k as f64 / 100.0;
        let (ix, iy) = g.cell_of(start.0 + u * (goal.0 - start.0), start.1 + u * (goal.1 - start.1));
        p.is_blocked(ix as usize, iy as usize)
    });
    assert!(crosses, "the straight line should be blocked by the furniture");
    assert!(length(&out) > straight + 0.3, "path {} m vs straight {straight} m", length(&out));
    assert!(info.points > 100 && info.points <= shared_types::channels::PATH_CAPACITY);
    // Even spacing of about path_spacing_m (1 cm).
    for w in out.valid_points().windows(2) {
        let d = (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
        assert!(d <= 0.0105, "segment {d} m");
    }
    // Every point keeps the safety distance, by brute force on the map itself.
    for (k, pt) in out.valid_points().iter().enumerate() {
        let c = brute_clearance(&g, pt.x, pt.y);
        assert!(c >= SAFETY - 1e-9, "point {k} ({:.3}, {:.3}) has clearance {c} m", pt.x, pt.y);
    }
    // The path goes round the east end of the table (x 0…1.7 m, y 2.2…2.8 m) plus the band.
    let at_table = out.valid_points().iter().find(|pt| (pt.y - 2.5).abs() < 0.01).unwrap();
    assert!(at_table.x >= 1.7 + SAFETY - 0.01, "passes the table at x = {}", at_table.x);
    assert_eq!(out.theta_end, std::f64::consts::FRAC_PI_2);
    assert!(out.points[out.len as usize - 1].t > 0.0);
}
