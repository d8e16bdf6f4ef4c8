//! The too-close check (thesis §6 step 2) on the thesis robot: outline per beam, trigger at the
//! margin exactly, more than `max_beams` beams needed, error codes and self-hits ignored.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod localize_common;

use localize_common as fx;
use perception::localize::{ScanGeometry, TooCloseZone};
use shared_types::config::perception::TooClose;

fn zone() -> (TooCloseZone, TooClose) {
    let cfg = fx::perception_config();
    let robot = fx::robot_config();
    let zone = TooCloseZone::new(&robot.geometry, &robot.laser.base_from_laser(), &fx::GEOMETRY, fx::BEAMS, &cfg.too_close, cfg.filters.self_hit_radius_m);
    (zone, cfg.too_close)
}

#[test]
fn outline_follows_the_footprint_from_the_laser() {
    let (zone, _) = zone();
    // Laser 0.15 m ahead of the axle; body 0.43 m long, 0.45 m wide, centred on the axle.
    let ahead = ((0.0 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let left = ((std::f64::consts::FRAC_PI_2 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let a = fx::GEOMETRY.angle(ahead);
    assert!((zone.outline()[ahead] - 0.065 / a.cos()).abs() < 1e-9, "{}", zone.outline()[ahead]);
    let l = fx::GEOMETRY.angle(left);
    assert!((zone.outline()[left] - 0.225 / l.sin()).abs() < 1e-9, "{}", zone.outline()[left]);
}

#[test]
fn triggers_exactly_at_the_margin() {
    let (zone, params) = zone();
    let outline = zone.outline().to_vec();
    let at = |offset: f64, count: usize| -> Vec<f64> {
        (0..fx::BEAMS).map(|i| if (300..300 + count).contains(&i) { outline[i] + params.margin_m + offset } else { 4.0 }).collect()
    };
    let n = params.max_beams as usize + 1;
    let inside = zone.check(&at(-1e-6, n));
    assert!(inside.too_close && inside.beams_inside == n as u32, "{inside:?}");
    assert!((inside.nearest_m - (params.margin_m - 1e-6)).abs() < 1e-9, "{inside:?}");
    let outside = zone.check(&at(1e-6, n));
    assert!(!outside.too_close && outside.beams_inside == 0, "{outside:?}");
    let few = zone.check(&at(-1e-6, n - 1));
    assert!(!few.too_close && few.beams_inside == params.max_beams, "max_beams inside is not yet too close: {few:?}");
}

#[test]
fn error_codes_and_self_hits_never_count() {
    let (zone, _) = zone();
    let mut ranges = vec![4.0; fx::BEAMS];
    for r in ranges.iter_mut().take(100) {
        *r = 0.007;
    }
    for r in ranges.iter_mut().skip(100).take(100) {
        *r = 0.04; // closer than the 5 cm self-hit radius
    }
    let verdict = zone.check(&ranges);
    assert_eq!(verdict.beams_inside, 0);
    assert!(!verdict.too_close);
    let none = zone.check(&[]);
    assert!(!none.too_close && none.nearest_m == f64::INFINITY);
}

#[test]
fn an_object_inside_the_outline_reads_negative() {
    let cfg = fx::perception_config();
    let robot = fx::robot_config();
    // A laser behind the body's front edge looking straight ahead: outline 0.065 m.
    let straight = ScanGeometry { start_angle: 0.0, angle_increment: 0.0, max_range: 5.6 };
    let zone = TooCloseZone::new(&robot.geometry, &robot.laser.base_from_laser(), &straight, 1, &cfg.too_close, 0.05);
    let v = zone.check(&[0.06]);
    assert!((v.nearest_m + 0.005).abs() < 1e-9 && v.beams_inside == 1, "{v:?}");
}

/// Inside the thesis footprint (0.43 × 0.45 m, centred on the axle) turned about `base` by β.
fn in_turned_footprint(x: f64, y: f64, beta: f64) -> bool {
    let (s, c) = (-beta).sin_cos();
    let (u, v) = (c * x - s * y, s * x + c * y);
    u.abs() <= 0.215 + 1e-9 && v.abs() <= 0.225 + 1e-9
}

#[test]
fn turn_zones_are_the_footprint_swept_by_a_turn_each_way() {
    let (zone, params) = zone();
    let horizon = perception::localize::too_close::TURN_HORIZON_RAD;
    let laser_x = 0.15;
    for (i, (&[left, right], &outline)) in zone.turn_zones().iter().zip(zone.outline()).enumerate() {
        assert!(left >= outline - 1e-12 && right >= outline - 1e-12, "beam {i}: the swept footprint contains the footprint");
        let a = fx::GEOMETRY.angle(i);
        let point = |r: f64| (laser_x + r * a.cos(), r * a.sin());
        // Just inside each zone the point lies in the footprint turned by some β of that
        // side; well outside it in none (sampled at 0.1°).
        for (range, sign) in [(left, 1.0), (right, -1.0)] {
            let hit = |r: f64| (0..=300).any(|k| {
                let (x, y) = point(r);
                in_turned_footprint(x, y, sign * horizon * k as f64 / 300.0)
            });
            assert!(hit(range - 1e-4), "beam {i} side {sign}: inside its zone at {range}");
            assert!(!hit(range + 3e-3), "beam {i} side {sign}: outside its zone beyond {range}");
        }
    }
    // The robot's right side (beam at −90°): a box 0.055 m off the body's side is outside
    // outline + margin, but inside the right turn zone + margin (a right turn swings the
    // front-right corner into it) and the left one (the rear-right corner).
    let right = ((-std::f64::consts::FRAC_PI_2 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let n = params.max_beams as usize + 1;
    let lo = right - n / 2;
    let beside: Vec<f64> = (0..fx::BEAMS)
        .map(|i| {
            if (lo..lo + n).contains(&i) {
                (0.225 + 0.055) / -fx::GEOMETRY.angle(i).sin()
            } else {
                4.0
            }
        })
        .collect();
    let v = zone.check(&beside);
    assert!(!v.too_close && v.beams_inside == 0, "{v:?}");
    assert!(v.turn_right_blocked && v.turn_beams_inside[1] == n as u32, "{v:?}");
    // Straight ahead (0.2 m past the front edge): only inside the margin of neither.
    let ahead = ((0.0 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let far: Vec<f64> = (0..fx::BEAMS).map(|i| if (ahead..ahead + n).contains(&i) { 0.065 + 0.2 } else { 4.0 }).collect();
    let v = zone.check(&far);
    assert!(!v.too_close && !v.turn_left_blocked && !v.turn_right_blocked, "{v:?}");
    // max_beams inside is not yet blocked.
    let few: Vec<f64> = (0..fx::BEAMS).map(|i| if (lo..lo + n - 1).contains(&i) { beside[i] } else { 4.0 }).collect();
    assert!(!zone.check(&few).turn_right_blocked);
}

#[test]
fn a_wall_at_the_soaks_start_margin_does_not_block_turning() {
    // The soak draws starts whose footprint keeps 0.12 m from walls: a wall 0.12 m off the
    // robot's left side must leave both turns allowed (the whole circle of the corners, 0.31 m
    // + margin, would refuse them for ever).
    let (zone, _) = zone();
    let wall: Vec<f64> = (0..fx::BEAMS)
        .map(|i| {
            let a = fx::GEOMETRY.angle(i);
            if a.sin() > 0.05 { (0.225 + 0.12) / a.sin() } else { 4.0 }
        })
        .collect();
    let v = zone.check(&wall);
    assert!(!v.too_close && !v.turn_left_blocked && !v.turn_right_blocked, "{v:?}");
}
