//! Footprint contact and clearance against walls and obstacles; obstacle schedules; contacts
//! counted once each with time and place; each scan step cast from the pose at its own time.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use common::{fixed, world};
use shared_types::{Pose2, Stamp};
use sim::lidar::{LidarModel, FRONT_STEP, STEPS, STEP_TIME_S};
use sim::scenario::Scenario;
use sim::simulation::Simulation;
use sim::truth::TruthTracker;
use sim::world::{Obstacle, Shape};

// The footprint is 0.43 m long, 0.45 m wide, centred on `base`.

#[test]
fn contact_with_a_wall_true_and_false() {
    let w = world(&[(1.0, -2.0, 1.2, 2.0)], vec![]);
    // Front edge at x = 0.215 + 0.7 = 0.915 m: 8.5 cm short of the wall's face at 1.0.
    let clear = Pose2::new(0.7, 0.0, 0.0);
    assert!(w.footprint_blocked(clear, 0.0).is_none());
    let c = w.clearance(clear, 0.0);
    assert!((c - 0.085).abs() < 0.011, "clearance {c}");
    // 2 cm into the wall.
    let touching = Pose2::new(0.805, 0.0, 0.0);
    assert!(w.footprint_blocked(touching, 0.0).unwrap().contains("wall"));
    assert_eq!(w.clearance(touching, 0.0), 0.0);
    // Turned 90°: the 0.45 m width now points along x, the half width 0.225 is what counts.
    assert!(w.footprint_blocked(Pose2::new(0.74, 0.0, std::f64::consts::FRAC_PI_2), 0.0).is_none());
    assert!(w.footprint_blocked(Pose2::new(0.79, 0.0, std::f64::consts::FRAC_PI_2), 0.0).is_some());
}

#[test]
fn contact_with_obstacles_true_and_false() {
    let w = world(&[], vec![
        fixed("disc", Shape::Circle { radius: 0.2 }, 1.0, 0.0),
        fixed("crate", Shape::Box { half_x: 0.1, half_y: 0.1, yaw: std::f64::consts::FRAC_PI_4 }, -1.0, 0.0),
    ]);
    // Disc: front edge 0.215 ahead of base; disc's near side at 0.8.
    let c = w.clearance(Pose2::new(0.5, 0.0, 0.0), 0.0);
    assert!((c - 0.085).abs() < 1e-9, "{c}");
    assert!(w.footprint_blocked(Pose2::new(0.6, 0.0, 0.0), 0.0).unwrap().contains("`disc`"));
    // Diamond: its corner points at +x, at −1 + 0.1·√2.
    let corner = -1.0 + 0.1 * std::f64::consts::SQRT_2;
    let c = w.clearance(Pose2::new(corner + 0.215 + 0.05, 0.0, 0.0), 0.0);
    assert!((c - 0.05).abs() < 1e-9, "{c}");
    assert!(w.footprint_blocked(Pose2::new(corner + 0.2, 0.0, 0.0), 0.0).unwrap().contains("`crate`"));
    // A small obstacle wholly inside the footprint still counts.
    let w = world(&[], vec![fixed("pebble", Shape::Circle { radius: 0.02 }, 0.0, 0.0)]);
    assert!(w.footprint_blocked(Pose2::default(), 0.0).is_some());
}

#[test]
fn obstacles_appear_move_and_disappear_on_schedule() {
    let walker = Obstacle {
        name: "walker".into(),
        shape: Shape::Circle { radius: 0.1 },
        waypoints: vec![(2.0, 2.0, -1.0), (4.0, 2.0, 1.0)],
        appear_s: 1.0,
        disappear_s: 5.0,
    };
    let w = world(&[], vec![walker]);
    let range_at = |t: f64| w.cast(0.0, 0.0, 0.0, t, 5.0);
    assert_eq!(range_at(0.99), None, "not yet there");
    assert_eq!(range_at(1.5), None, "there, but waiting at (2, −1), off the beam");
    let r = range_at(3.0).unwrap();
    assert!((r - 1.9).abs() < 1e-9, "crossing the beam at (2, 0) at t = 3: {r}");
    assert_eq!(range_at(3.2), None, "moved on: centre at (2, 0.2)");
    let o = &w.obstacles()[0];
    assert_eq!(o.at(4.5).map(|p| (p.cx, p.cy)), Some((2.0, 1.0)), "held at the last waypoint");
    assert!(o.at(5.0).is_none(), "gone at disappear_s");
}

#[test]
fn contacts_are_counted_once_with_time_and_place() {
    let w = world(&[], vec![Obstacle {
        name: "door".into(),
        shape: Shape::Box { half_x: 0.1, half_y: 1.0, yaw: 0.0 },
        waypoints: vec![(0.0, 0.3, 0.0)],
        appear_s: 1.0,
        disappear_s: 2.0,
    }]);
    let mut tracker = TruthTracker::new();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    for k in 0..400 {
        let t = k as f64 * 0.01;
        tracker.update(&w, pose, t, Stamp::from_secs_f64(100.0 + t));
    }
    assert_eq!(tracker.collisions(), 1);
    let contact = tracker.last_contact().unwrap();
    assert!((contact.t - 1.0).abs() < 1e-9 && contact.pose == pose);
    assert_eq!(contact.stamp, Stamp::from_secs_f64(101.0));
    assert!(tracker.clearance_m() > 0.5, "clear again after the door went");
}

#[test]
fn a_turning_robot_skews_the_sweep() {
    // Lockstep: the robot turns on the spot while the lidar sweeps. Each step must be cast from
    // the heading at its own time, so a beam at step s points where a still robot's step
    // s + (turn during s·97.66 µs)/step-angle would.
    let scenario = Scenario::load(&common::repo().join("configs/scenarios/thesis_a_to_b.toml")).unwrap();
    let start = Stamp::from_secs_f64(1000.0);
    let mut sim = Simulation::new(&scenario, start);
    for _ in 0..2000 {
        sim.command(0.9, 0.1); // left back, right forward: counter-clockwise
        sim.step(0.001);
    }
    let scan_start = sim.stamp_at(sim.state().t);
    for _ in 0..100 {
        sim.command(0.9, 0.1);
        sim.step(0.001);
    }
    let mut model = LidarModel::new(0.0, 5.6, 0).unwrap();
    let mut ranges = [0u16; STEPS];
    sim.scan(&mut model, scan_start, &mut ranges);
    // Recompute a few steps by hand from the interpolated history.
    let mount = scenario.robot.laser.base_from_laser();
    let mut entries = Vec::new();
    sim.history().copy_span(scan_start, scan_start.add_secs_f64(0.08), &mut entries);
    let omega = sim.state().omega;
    assert!(omega > 0.3, "turning counter-clockwise at {omega} rad/s");
    let first = sim::history::interpolate(&entries, scan_start).unwrap();
    let last = sim::history::interpolate(&entries, scan_start.add_secs_f64(700.0 * STEP_TIME_S)).unwrap();
    assert!((last.theta - first.theta - omega * 700.0 * STEP_TIME_S).abs() < 1e-3, "history follows the turn");
    for step in [44usize, FRONT_STEP, 725] {
        let stamp = scan_start.add_secs_f64(step as f64 * STEP_TIME_S);
        let base = sim::history::interpolate(&entries, stamp).unwrap();
        let laser = base.compose(&mount);
        let mut m = LidarModel::new(0.0, 5.6, 0).unwrap();
        let expected = m.measure(sim.world(), laser, step, stamp.secs_since(start));
        assert_eq!(ranges[step], expected, "step {step}");
    }
    let still = first.compose(&mount);
    let mut m = LidarModel::new(0.0, 5.6, 0).unwrap();
    let differs = (44..=725).filter(|&s| m.measure(sim.world(), still, s, 2.0) != ranges[s]).count();
    assert!(differs > 100, "only {differs} steps differ from a frozen pose");
}

#[test]
fn driving_into_the_table_is_one_collision_with_its_place() {
    // Lockstep: from (0.8, 1.6) straight north into the long table (y = 2.2 in maps/lab).
    let dir = tempfile::tempdir().unwrap();
    let path = common::lab_scenario(dir.path(), "crash", "");
    let text = std::fs::read_to_string(&path).unwrap().replace("start = { x = 0.5, y = 1.0, theta = 0.7853981633974483 }", "start = { x = 0.8, y = 1.6, theta = 1.5707963267948966 }");
    std::fs::write(&path, text).unwrap();
    let scenario = Scenario::load(&path).unwrap();
    let mut sim = Simulation::new(&scenario, Stamp::from_secs_f64(50.0));
    for _ in 0..20_000 {
        sim.command(0.1, 0.1);
        sim.step(0.001);
    }
    let truth = sim.truth();
    assert_eq!(truth.collisions, 1, "one contact, counted once although it lasts");
    // The front edge (0.215 m ahead of base) met the table's edge at y = 2.2 (to a cell).
    let y = truth.last_collision_pose.y;
    assert!((y + 0.215 - 2.2).abs() < 0.02, "contact at base y = {y}");
    assert!(truth.last_collision_stamp > Stamp::from_secs_f64(50.0));
    assert_eq!(truth.clearance_m, 0.0);
    assert_eq!(truth.min_clearance_m, 0.0);
}

#[test]
fn the_emulator_source_casts_like_the_lockstep_scan() {
    use sim::emulator::RangeSource;
    // A driven lockstep run whose start lies in the past of the host clock, so the source's
    // sweep is fully covered by history and it need not wait.
    let scenario = Scenario::load(&common::repo().join("configs/scenarios/moving_obstacle.toml")).unwrap();
    let start = Stamp::now().add_secs_f64(-10.0);
    let mut sim = Simulation::new(&scenario, start);
    for _ in 0..3000 {
        sim.command(0.2, 0.15);
        sim.step(0.001);
    }
    let scan_start = sim.stamp_at(2.5);
    let mut source = sim::source::WorldSource::new(&sim, LidarModel::new(0.0, 5.6, 0).unwrap());
    let mut from_source = [0u16; STEPS];
    assert!(source.fill(scan_start, &mut from_source));
    let mut from_sim = [0u16; STEPS];
    sim.scan(&mut LidarModel::new(0.0, 5.6, 0).unwrap(), scan_start, &mut from_sim);
    assert_eq!(from_source, from_sim);
    assert!(from_sim[44..=725].iter().all(|&r| r >= 20), "every beam hits something in the lab");
}
