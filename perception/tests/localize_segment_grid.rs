//! The per-cell segment table (issue 18, `localize/segment_grid.rs`) is exact: on the Nav2 depot
//! map and the 1 cm lab, `Cloud::closest` returns the distance of the nearest wall segment found
//! by brute force over every segment wherever the table answers (within its 0.2 m of a wall).
//! Farther, the k-d-tree fallback (4 nearest midpoints, as before the table) may pick a farther
//! segment, never a nearer one than exists. `Cloud::closest_within` is `closest` cut at a limit.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

mod localize_common;

use localize_common as fx;
use perception::localize::map_cloud;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shared_types::map::load_map;

fn brute_d2(points: &[[f64; 2]], halves: &[[f64; 2]], q: [f64; 2]) -> f64 {
    points
        .iter()
        .zip(halves)
        .map(|(m, h)| {
            let (dx, dy) = (q[0] - m[0], q[1] - m[1]);
            let h2 = h[0] * h[0] + h[1] * h[1];
            let t = ((dx * h[0] + dy * h[1]) / h2).clamp(-1.0, 1.0);
            let (rx, ry) = (q[0] - m[0] - t * h[0], q[1] - m[1] - t * h[1]);
            rx * rx + ry * ry
        })
        .fold(f64::INFINITY, f64::min)
}

fn check(map: &str, queries: usize) {
    let grid = load_map(&fx::repo().join(map)).unwrap().1;
    let cloud = map_cloud(&grid).unwrap();
    let (points, halves) = (cloud.points(), cloud.half_segments());
    let mut rng = StdRng::seed_from_u64(7);
    let (mut near, mut far) = (0, 0);
    for _ in 0..queries {
        // Around a random wall segment, up to 0.4 m away: both sides of the table's 0.2 m cutoff.
        let m = points[rng.random_range(0..points.len())];
        let q = [m[0] + rng.random_range(-0.4..0.4), m[1] + rng.random_range(-0.4..0.4)];
        let want = brute_d2(points, halves, q);
        let got = cloud.closest(q).d2;
        if want.sqrt() < 0.19 {
            assert!((got - want).abs() <= 1e-12, "{map}: query {q:?}: closest d² {got}, nearest segment {want}");
        } else {
            assert!(got >= want - 1e-12, "{map}: query {q:?}: closest d² {got} below the nearest segment's {want}");
        }
        // `closest_within` answers far queries from the table alone: it must agree with
        // `closest` on every limit, below and above the table's reach (0.2 m).
        for limit in [0.05, 0.1, 0.15, 0.17, 0.3, 0.5] {
            let within = cloud.closest_within(q, limit);
            let full = cloud.closest(q);
            assert_eq!(within, (full.d2 <= limit * limit).then_some(full), "{map}: query {q:?}, limit {limit} m");
            if within.is_none() {
                assert!(want > limit * limit, "{map}: query {q:?}: none within {limit} m, but a segment at {} m", want.sqrt());
            }
        }
        if want.sqrt() < 0.19 {
            near += 1;
        } else {
            far += 1;
        }
    }
    assert!(near > queries / 4 && far > queries / 10, "{map}: {near} near, {far} far queries");
}

#[test]
fn closest_is_the_nearest_segment_on_the_depot() {
    check("maps/nav2-depot.yaml", 1500);
}

#[test]
fn closest_is_the_nearest_segment_on_the_lab() {
    check("maps/lab.yaml", 600);
}
