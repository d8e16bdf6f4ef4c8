//! The time law, checked numerically along real paths: segment speeds, accelerations, yaw rates,
//! yaw accelerations and wheel speeds never exceed their limits; slower near obstacles.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod plan_common;

use perception::plan::{time_law, Limits, TimingScratch};
use plan_common::*;
use shared_types::channels::PathPoint;
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;
use shared_types::{Pose2, Stamp};

const TOL: f64 = 1e-6;

fn limits() -> Limits {
    let (c, track) = repo_config();
    Limits {
        v_max: c.v_max_mps,
        a_max: c.a_max_mps2,
        omega_max: c.omega_max_radps,
        alpha_max: c.alpha_max_radps2,
        wheel_max: c.wheel_speed_max_mps,
        track,
        slow_from: c.safety_distance_m,
        slow_span: c.slow_clearance_m,
        slow_factor: c.slow_speed_factor,
    }
}

/// Recomputes every rate from (x, y, t) by finite differences and asserts the limits; starts
/// and ends at rest. Returns the segment speeds.
fn assert_within_limits(points: &[PathPoint], lim: &Limits) -> Vec<f64> {
    let n = points.len();
    let seg: Vec<f64> = points.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).collect();
    let dt: Vec<f64> = points.windows(2).map(|w| w[1].t - w[0].t).collect();
    assert!(dt.iter().all(|&d| d >= 0.0), "times decrease");
    for (i, (&s, &d)) in seg.iter().zip(&dt).enumerate() {
        assert!(s == 0.0 || d > 0.0, "segment {i} of {s} m takes no time");
    }
    let v: Vec<f64> = seg.iter().zip(&dt).map(|(&s, &d)| if d > 0.0 { s / d } else { 0.0 }).collect();
    let heading: Vec<f64> = points.windows(2).map(|w| (w[1].y - w[0].y).atan2(w[1].x - w[0].x)).collect();
    let mut omega = vec![0.0; n];
    for j in 1..n - 1 {
        omega[j] = wrap_angle(heading[j] - heading[j - 1]) / ((dt[j - 1] + dt[j]) / 2.0);
    }
    for i in 0..n - 1 {
        assert!(v[i] <= lim.v_max * (1.0 + TOL), "v {} at segment {i}", v[i]);
        let alpha = (omega[i + 1] - omega[i]).abs() / dt[i];
        assert!(alpha <= lim.alpha_max * (1.0 + TOL), "α {alpha} at segment {i}");
    }
    for j in 0..n {
        let (v0, d0) = if j == 0 { (0.0, 0.0) } else { (v[j - 1], dt[j - 1]) };
        let (v1, d1) = if j == n - 1 { (0.0, 0.0) } else { (v[j], dt[j]) };
        let a = (v1 - v0).abs() / ((d0 + d1) / 2.0);
        assert!(a <= lim.a_max * (1.0 + TOL), "a {a} at vertex {j}");
        assert!(omega[j].abs() <= lim.omega_max * (1.0 + TOL), "ω {} at vertex {j}", omega[j]);
        let wheel = v0.max(v1) + omega[j].abs() * lim.track / 2.0;
        assert!(wheel <= lim.wheel_max * (1.0 + TOL), "wheel {wheel} at vertex {j}");
    }
    v
}

#[test]
fn lab_path_respects_every_limit_and_slows_near_obstacles() {
    let yaml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/lab.yaml");
    let (_, g) = load_map(&yaml).unwrap();
    let mut p = planner(&g, 0.43);
    let mut out = empty_path();
    let info = p.plan(Pose2::new(0.5, 1.0, 0.0), Pose2::new(2.0, 4.0, 0.0), 1, Stamp::ZERO, &mut out).unwrap();
    assert!(info.time_scale < 1.001, "global slow-down {}", info.time_scale);
    let lim = limits();
    let v = assert_within_limits(out.valid_points(), &lim);
    let pts = out.valid_points();
    let clearance = |k: usize| {
        let (ix, iy) = g.cell_of(pts[k].x, pts[k].y);
        p.clearance_m(ix as usize, iy as usize)
    };
    let mut slowed = false;
    for (i, &vi) in v.iter().enumerate() {
        // Point speeds are capped; a segment's mean speed lies between its two points' speeds.
        let c = clearance(i).max(clearance(i + 1));
        let near = ((c - lim.slow_from) / lim.slow_span).clamp(0.0, 1.0);
        let cap = lim.v_max * (lim.slow_factor + (1.0 - lim.slow_factor) * near);
        assert!(vi <= cap * (1.0 + 1e-3) + 1e-9, "segment {i}: {vi} m/s at clearance {c} m exceeds {cap}");
        slowed |= near < 0.5;
    }
    assert!(slowed, "the lab path should pass close to something");
    let top = v.iter().cloned().fold(0.0, f64::max);
    assert!(top > 0.5 * lim.v_max, "the law should not crawl everywhere: top speed {top}");
    let end = pts[pts.len() - 1].t;
    let length = length(&out);
    assert!(end >= length / lim.v_max, "{end} s is faster than v_max over {length} m");
}

#[test]
fn zigzag_with_sharp_corners_respects_every_limit() {
    // 90° corners every 0.3 m at 1 cm spacing, far from any obstacle.
    let mut pts = vec![(0.0, 0.0)];
    let dirs = [(1.0, 0.0), (0.0, 1.0)];
    for leg in 0..6 {
        let (dx, dy) = dirs[leg % 2];
        for _ in 0..30 {
            let &(x, y) = pts.last().unwrap();
            pts.push((x + 0.01 * dx, y + 0.01 * dy));
        }
    }
    let clearance = vec![10.0; pts.len()];
    let lim = limits();
    let mut times = Vec::new();
    let scale = time_law(&pts, &clearance, &lim, &mut TimingScratch::default(), &mut times);
    assert!(scale < 1.001, "the local caps alone should meet the limits, not a global slow-down of {scale}");
    let path: Vec<PathPoint> = pts.iter().zip(&times).map(|(&(x, y), &t)| PathPoint { x, y, t }).collect();
    let v = assert_within_limits(&path, &lim);
    // Straights are faster than corners.
    let corner = v[29].max(v[30]);
    let straight = v[15];
    assert!(straight > 3.0 * corner, "straight {straight} vs corner {corner}");
}

#[test]
fn near_obstacles_the_speed_is_capped_by_the_clearance() {
    let pts: Vec<(f64, f64)> = (0..=400).map(|i| (i as f64 * 0.01, 0.0)).collect();
    let lim = limits();
    let free = vec![10.0; pts.len()];
    let close = vec![lim.slow_from; pts.len()];
    let mut scratch = TimingScratch::default();
    let (mut t_free, mut t_close) = (Vec::new(), Vec::new());
    time_law(&pts, &free, &lim, &mut scratch, &mut t_free);
    time_law(&pts, &close, &lim, &mut scratch, &mut t_close);
    let mid_speed = |t: &[f64]| 0.01 / (t[201] - t[200]);
    assert!((mid_speed(&t_free) - lim.v_max).abs() < 1e-6 * lim.v_max, "free: {}", mid_speed(&t_free));
    assert!((mid_speed(&t_close) - lim.slow_factor * lim.v_max).abs() < 1e-6 * lim.v_max, "close: {}", mid_speed(&t_close));
}
