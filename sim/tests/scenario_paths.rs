//! The shipped scenarios do what their descriptions say, checked against perception's own planner
//! (thesis §7) on maps/lab: the obstacles stand on the planned A → B path, and the board of
//! `goal_unreachable` really cuts the goal off until it disappears.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use perception::plan::{PlanSettings, Planner};
use shared_types::channels::TimedPath;
use shared_types::config::PerceptionConfig;
use shared_types::map::{OccupancyGrid, OCCUPIED};
use shared_types::Stamp;
use sim::scenario::Scenario;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&common::repo().join("configs/scenarios").join(name)).unwrap()
}

fn plan(grid: &OccupancyGrid, s: &Scenario) -> Result<Vec<(f64, f64)>, String> {
    let cfg: PerceptionConfig = shared_types::config::load(&common::repo().join("configs/perception.toml")).unwrap();
    let settings = PlanSettings::new(&cfg.planner, s.robot.geometry.track_m).unwrap();
    let mut planner = Planner::new(grid, settings).unwrap();
    let mut out = Box::new(TimedPath::EMPTY);
    planner.plan(s.start(), s.file.goal.pose(), 1, Stamp::from_nanos(1), &mut out).map_err(|e| e.to_string())?;
    Ok(out.points[..out.len as usize].iter().map(|p| (p.x, p.y)).collect())
}

/// `grid` with the obstacles present at time `t` burnt in.
fn with_obstacles(s: &Scenario, t: f64) -> OccupancyGrid {
    let mut grid = s.world.grid().clone();
    for iy in 0..grid.height as i64 {
        for ix in 0..grid.width as i64 {
            let (x, y) = grid.cell_center(ix, iy);
            let inside = s.world.placed_at(t).any(|(_, p)| p.ray(x, y, 1.0, 0.0) == Some(0.0));
            if inside {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    grid
}

fn distance_to_path(path: &[(f64, f64)], x: f64, y: f64) -> f64 {
    path.iter().map(|&(px, py)| (px - x).hypot(py - y)).fold(f64::INFINITY, f64::min)
}

#[test]
fn the_appearing_box_and_the_person_stand_on_the_planned_path() {
    let s = scenario("thesis_a_to_b.toml");
    let path = plan(s.world.grid(), &s).unwrap();
    assert!(path.len() > 10);
    for (file, t) in [("obstacle_appears.toml", 16.0), ("person_stop_zone.toml", 10.0)] {
        let o = scenario(file);
        let (_, placed) = o.world.placed_at(t).next().unwrap();
        let d = distance_to_path(&path, placed.cx, placed.cy);
        // Within half the body width (0.225 m) of the path's centre line: the body would hit it.
        println!("{file}: obstacle centre {d:.3} m from the path");
        assert!(d < 0.225, "{file}: obstacle centre {d:.3} m from the path");
        assert!(o.world.placed_at(0.0).next().is_none(), "{file}: not there at the start");
    }
}

#[test]
fn the_walker_crosses_the_planned_path() {
    let s = scenario("moving_obstacle.toml");
    let path = plan(s.world.grid(), &s).unwrap();
    let near = (0..1200).filter(|k| {
        let (_, p) = s.world.placed_at(*k as f64 * 0.1).next().unwrap();
        distance_to_path(&path, p.cx, p.cy) < 0.225
    }).count();
    println!("walker on the path in {near} of 1200 samples");
    assert!(near > 10, "the walker is on the path for only {near} of 1200 samples");
}

#[test]
fn the_board_cuts_the_goal_off_until_it_goes() {
    let s = scenario("goal_unreachable.toml");
    let e = plan(&with_obstacles(&s, 1.0), &s).unwrap_err();
    println!("with the board: {e}");
    assert!(!e.is_empty());
    assert!(plan(&with_obstacles(&s, 41.0), &s).is_ok());
}
