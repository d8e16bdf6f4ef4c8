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

#[test]
fn turn_zone_is_the_circle_the_corners_sweep() {
    let (zone, params) = zone();
    // Body 0.45 × 0.43 m centred on the axle: the corners turn on a circle of 0.311 m about
    // `base`; the laser sits 0.15 m ahead of it, so straight ahead the circle is 0.161 m away,
    // straight to the side sqrt(0.311² − 0.15²).
    let reach = 0.215f64.hypot(0.225);
    let ahead = ((0.0 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let a = fx::GEOMETRY.angle(ahead);
    let expected = -0.15 * a.cos() + (reach * reach - (0.15 * a.sin()).powi(2)).sqrt();
    assert!((zone.turn_circle()[ahead] - expected).abs() < 1e-9, "{} vs {expected}", zone.turn_circle()[ahead]);
    for (i, (&turn, &outline)) in zone.turn_circle().iter().zip(zone.outline()).enumerate() {
        assert!(turn >= outline - 1e-12, "beam {i}: the circle contains the outline ({turn} < {outline})");
    }
    // An object between outline + margin and circle + margin on more than max_beams beams:
    // not too close for straight motion, but a turn is refused.
    let n = params.max_beams as usize + 1;
    let left = ((std::f64::consts::FRAC_PI_2 - fx::GEOMETRY.start_angle) / fx::GEOMETRY.angle_increment).round() as usize;
    let between: Vec<f64> = (0..fx::BEAMS)
        .map(|i| if (left..left + n).contains(&i) { (zone.outline()[i] + zone.turn_circle()[i]) / 2.0 + params.margin_m } else { 4.0 })
        .collect();
    for i in left..left + n {
        assert!(zone.turn_circle()[i] - zone.outline()[i] > 0.02, "beam {i} has room between outline and circle");
    }
    let v = zone.check(&between);
    assert!(!v.too_close && v.beams_inside == 0, "{v:?}");
    assert!(v.turn_blocked && v.turn_beams_inside == n as u32, "{v:?}");
    // Just outside circle + margin: nothing refused; max_beams inside: not yet.
    let outside: Vec<f64> = (0..fx::BEAMS).map(|i| zone.turn_circle()[i] + params.margin_m + 1e-6).collect();
    let v = zone.check(&outside);
    assert!(!v.turn_blocked && v.turn_beams_inside == 0, "{v:?}");
    let few: Vec<f64> = (0..fx::BEAMS).map(|i| if (left..left + n - 1).contains(&i) { between[i] } else { 4.0 }).collect();
    assert!(!zone.check(&few).turn_blocked);
}
