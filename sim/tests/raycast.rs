//! The lidar ray caster against analytic shapes, the wall grid, error codes and sweep timing.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use common::{fixed, world};
use shared_types::Pose2;
use sim::lidar::{self, LidarModel, CODE_NO_RETURN, CODE_TOO_NEAR, STEPS};
use sim::scenario::Scenario;
use sim::world::{Obstacle, Shape};

const MM: f64 = 0.001;

#[test]
fn box_and_circle_ranges_are_exact() {
    let w = world(&[], vec![
        fixed("box", Shape::Box { half_x: 0.5, half_y: 0.5, yaw: 0.0 }, 3.0, 0.0),
        fixed("disc", Shape::Circle { radius: 0.5 }, 0.0, 3.0),
    ]);
    let r = w.cast(0.0, 0.0, 0.0, 0.0, 5.6).unwrap();
    assert!((r - 2.5).abs() < MM, "box: {r}");
    let r = w.cast(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 5.6).unwrap();
    assert!((r - 2.5).abs() < MM, "circle: {r}");
    // A beam grazing the disc off-centre: chord geometry, |o − c|² − (t·d)… solved by hand.
    let angle = (0.3f64 / 3.0).atan() + std::f64::consts::FRAC_PI_2;
    let r = w.cast(0.0, 0.0, angle, 0.0, 5.6).unwrap();
    let (dy, dx) = angle.sin_cos();
    let (px, py) = (r * dx, r * dy);
    assert!(((px * px + (py - 3.0).powi(2)).sqrt() - 0.5).abs() < MM, "hit point not on the circle");
}

#[test]
fn wall_at_a_known_angle() {
    for alpha_deg in [0.0f64, 20.0, 45.0, 60.0] {
        let alpha = alpha_deg.to_radians();
        // A 10 cm thick wall through (2, 0) whose normal points at angle alpha.
        let w = world(&[], vec![fixed("wall", Shape::Box { half_x: 0.05, half_y: 4.0, yaw: alpha }, 2.0, 0.0)]);
        for beam_deg in [-20.0f64, 0.0, 15.0] {
            let beam = beam_deg.to_radians();
            // Near face: n·(p − c) = −0.05 with p = t·(cos β, sin β).
            let expected = (2.0 * alpha.cos() - 0.05) / (beam - alpha).cos();
            let r = w.cast(0.0, 0.0, beam, 0.0, 5.6).unwrap();
            assert!((r - expected).abs() < MM, "alpha {alpha_deg}°, beam {beam_deg}°: {r} vs {expected}");
        }
    }
}

#[test]
fn grid_walls_hit_the_cell_edge() {
    // Cells whose centres lie in [3.0, 3.1] × [−2, 2]: the wall's face is the cell edge x = 3.0.
    let w = world(&[(3.0, -2.0, 3.1, 2.0)], vec![]);
    let r = w.cast(0.0, 0.0, 0.0, 0.0, 5.6).unwrap();
    assert!((r - 3.0).abs() < MM, "{r}");
    let beam = 0.4f64;
    let r = w.cast(0.0, 0.0, beam, 0.0, 5.6).unwrap();
    assert!((r - 3.0 / beam.cos()).abs() < MM, "{r}");
}

#[test]
fn sphere_tracing_agrees_with_a_fine_march_on_the_lab_map() {
    let scenario = Scenario::load(&common::repo().join("configs/scenarios/thesis_a_to_b.toml")).unwrap();
    let w = &scenario.world;
    let grid = w.grid();
    let mut checked = 0;
    for k in 0..200 {
        let (x, y) = (0.3 + 2.4 * ((k * 37) % 100) as f64 / 100.0, 0.3 + 4.4 * ((k * 53) % 100) as f64 / 100.0);
        let (ix, iy) = grid.cell_of(x, y);
        if grid.get(ix, iy) != Some(0) {
            continue;
        }
        let angle = k as f64 * 0.731;
        let (dy, dx) = angle.sin_cos();
        let mut t = 0.0;
        let marched = loop {
            let (ix, iy) = grid.cell_of(x + t * dx, y + t * dy);
            match grid.get(ix, iy) {
                Some(v) if v >= 50 => break Some(t),
                None => break None,
                _ => t += 0.0001,
            }
            if t > 5.6 {
                break None;
            }
        };
        let cast = w.cast(x, y, angle, 0.0, 5.6);
        match (cast, marched) {
            (Some(a), Some(b)) => assert!((a - b).abs() < MM, "ray {k} from ({x}, {y}) at {angle}: cast {a}, march {b}"),
            (a, b) => assert_eq!(a.is_some(), b.is_some(), "ray {k}: cast {a:?}, march {b:?}"),
        }
        checked += 1;
    }
    assert!(checked > 100, "only {checked} rays started in free space");
}

#[test]
fn beams_without_return_get_error_codes() {
    // Nothing in reach: code 0. A wall beyond the maximum range: code 0 as well.
    let w = world(&[(4.5, -5.0, 5.0, 5.0)], vec![]);
    let mut model = LidarModel::new(0.0, 4.0, 1).unwrap();
    let front = lidar::FRONT_STEP;
    assert_eq!(model.measure(&w, Pose2::new(0.0, 0.0, 0.0), front, 0.0), CODE_NO_RETURN);
    assert_eq!(model.measure(&w, Pose2::new(0.0, 0.0, std::f64::consts::PI), front, 0.0), CODE_NO_RETURN);
    // In range: the wall's face at 4.5 m with a 5 m maximum.
    let mut model = LidarModel::new(0.0, 5.0, 1).unwrap();
    assert_eq!(model.measure(&w, Pose2::new(0.0, 0.0, 0.0), front, 0.0), 4500);
    // Inside an obstacle (nearer than 20 mm): code 19.
    let w = world(&[], vec![fixed("lid", Shape::Circle { radius: 0.01 }, 0.0, 0.0)]);
    assert_eq!(model.measure(&w, Pose2::new(0.0, 0.0, 0.0), front, 0.0), CODE_TOO_NEAR);
}

#[test]
fn noise_has_the_configured_spread() {
    let w = world(&[], vec![fixed("box", Shape::Box { half_x: 0.5, half_y: 3.0, yaw: 0.0 }, 2.5, 0.0)]);
    let mut model = LidarModel::new(0.01, 5.6, 7).unwrap();
    let values: Vec<f64> = (0..4000).map(|_| model.measure(&w, Pose2::default(), lidar::FRONT_STEP, 0.0) as f64).collect();
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt();
    assert!((mean - 2000.0).abs() < 1.0, "mean {mean} mm");
    assert!((sd - 10.0).abs() < 1.0, "sd {sd} mm");
}

#[test]
fn each_step_is_measured_at_its_own_time() {
    // The laser sits inside a disc that appears 50 ms into the sweep: earlier steps see the wall,
    // later steps are too near (code 19). The switch must fall on step 512 (50 ms / 97.66 µs).
    let disc = Obstacle { name: "lid".into(), shape: Shape::Circle { radius: 0.05 }, waypoints: vec![(0.0, 0.0, 0.0)], appear_s: 10.05, disappear_s: f64::INFINITY };
    let w = world(&[(-3.0, -3.0, 3.0, -2.9), (-3.0, 2.9, 3.0, 3.0), (-3.0, -3.0, -2.9, 3.0), (2.9, -3.0, 3.0, 3.0)], vec![disc]);
    let mut model = LidarModel::new(0.0, 5.6, 1).unwrap();
    let mut ranges = [0u16; STEPS];
    let mut times = Vec::new();
    model.sweep(&w, |step| {
        let t = 10.0 + step as f64 * lidar::STEP_TIME_S;
        times.push((step, t));
        (Pose2::default(), t)
    }, &mut ranges);
    assert_eq!(times.first().map(|s| s.0), Some(lidar::FIRST_STEP));
    assert_eq!(times.len(), 682);
    let switch = (lidar::FIRST_STEP..=lidar::LAST_STEP).find(|&s| ranges[s] == CODE_TOO_NEAR).unwrap();
    assert_eq!(switch, 512);
    assert!(ranges[lidar::FIRST_STEP..512].iter().all(|&r| r > 2800), "steps before the disc see the walls");
    assert!(ranges[512..=lidar::LAST_STEP].iter().all(|&r| r == CODE_TOO_NEAR));
    assert!(ranges[..lidar::FIRST_STEP].iter().all(|&r| r == CODE_NO_RETURN), "outside the 240° field");
}
