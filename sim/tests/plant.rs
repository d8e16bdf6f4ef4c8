//! The motor plant: the duty equation, the lag, the encoders, turning, hold versus watchdog.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use shared_types::config::RobotConfig;
use shared_types::Pose2;
use sim::efficiency::duty_to_wheel_speed;
use sim::plant::Plant;
use sim::scenario::{OnDutyTimeout, PlantConfig};

fn robot() -> RobotConfig {
    shared_types::config::load(&common::repo().join("configs/robot.toml")).unwrap()
}

fn plant_config(on_duty_timeout: OnDutyTimeout) -> PlantConfig {
    PlantConfig { on_duty_timeout, efficiency: vec![[0.45, 1.0], [0.0, 1.0]], ..PlantConfig::default() }
}

#[test]
fn duty_equation_inverts_the_thesis_formula() {
    let r = robot();
    // Thesis §1: 67.5 mm/s wheel speed ↔ 12.08 % below neutral → duty 0.5 − 0.1208·…; check the
    // forward formula PWM = 0.5 − 0.5·i·60·v/(n_max·r·2π) round-trips.
    for v in [0.0, 0.0675, 0.089] {
        let duty = 0.5 - 0.5 * r.drive.gear_ratio * 60.0 * v / (r.drive.motor_max_rpm * r.drive.wheel_radius_m * 2.0 * std::f64::consts::PI);
        assert!((duty_to_wheel_speed(&r.drive, duty) - v).abs() < 1e-12);
    }
    assert!((duty_to_wheel_speed(&r.drive, 0.0) - r.drive.max_wheel_speed_mps()).abs() < 1e-12);
    assert!(duty_to_wheel_speed(&r.drive, 0.7) < 0.0, "above 0.5 drives backward");
}

#[test]
fn lag_reaches_63_percent_after_one_time_constant() {
    let r = robot();
    let cfg = plant_config(OnDutyTimeout::Hold);
    let mut p = Plant::new(&r, &cfg, Pose2::default(), 0);
    let target = duty_to_wheel_speed(&r.drive, 0.2);
    for _ in 0..100 {
        p.command(0.2, 0.2);
        p.step(0.001);
    }
    let v = p.state().v;
    assert!((v / target - (1.0 - (-1.0f64).exp())).abs() < 0.01, "v {v} of {target}");
}

#[test]
fn encoders_count_255_times_14_pulses_per_wheel_turn() {
    let r = robot();
    let mut p = Plant::new(&r, &plant_config(OnDutyTimeout::Hold), Pose2::default(), 0);
    let circumference = 2.0 * std::f64::consts::PI * r.drive.wheel_radius_m;
    while p.state().pulses.0 < 3570 {
        p.command(0.1, 0.1);
        p.step(0.001);
    }
    // Efficiency 1 here, so the floor distance at 3570 pulses is one wheel turn (less the lag's
    // unfinished part, which is bounded by v·τ).
    let x = p.state().pose.x;
    assert!((x - circumference).abs() < 0.002, "{x} vs {circumference}");
}

#[test]
fn opposite_duties_turn_on_the_spot() {
    let r = robot();
    let mut p = Plant::new(&r, &plant_config(OnDutyTimeout::Hold), Pose2::new(1.0, 1.0, 0.0), 0);
    for _ in 0..5000 {
        p.command(0.6, 0.4); // left backward, right forward: counter-clockwise
        p.step(0.001);
    }
    let s = p.state();
    assert!(s.omega > 0.0 && s.v.abs() < 1e-9);
    assert!(s.pose.distance_to(&Pose2::new(1.0, 1.0, 0.0)) < 1e-9);
}

#[test]
fn silent_controller_holds_or_goes_neutral() {
    let r = robot();
    for (mode, moving) in [(OnDutyTimeout::Hold, true), (OnDutyTimeout::Neutral, false)] {
        let mut p = Plant::new(&r, &plant_config(mode), Pose2::default(), 0);
        p.command(0.2, 0.2);
        for _ in 0..2000 {
            p.step(0.001); // no further duties for 2 s (timeout 0.1 s)
        }
        let s = p.state();
        assert_eq!(s.v > 0.01, moving, "{mode:?}: v {}", s.v);
        assert_eq!(s.duties == (0.2, 0.2), moving, "{mode:?}: {:?}", s.duties);
    }
}
