//! Helpers shared by the planner tests: hand-made grids, a brute-force inflation and a plain
//! Dijkstra, written independently of the planner so they can judge it.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)] // test helpers

use std::collections::BinaryHeap;

use perception::plan::{PlanSettings, Planner};
use shared_types::channels::TimedPath;
use shared_types::config::perception::Planner as PlannerConfig;
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

/// The repository's `[planner]` table and the robot's wheel track.
pub fn repo_config() -> (PlannerConfig, f64) {
    let dir = config::repo_configs_dir();
    let p: PerceptionConfig = config::load(&dir.join("perception.toml")).unwrap();
    let r: RobotConfig = config::load(&dir.join("robot.toml")).unwrap();
    (p.planner, r.geometry.track_m)
}

/// Settings from the repository config with another safety distance.
pub fn settings(safety_m: f64) -> PlanSettings {
    let (mut c, track) = repo_config();
    c.safety_distance_m = safety_m;
    c.replan_margin_m = c.replan_margin_m.min(safety_m / 2.0);
    PlanSettings::new(&c, track).unwrap()
}

/// A free `w × h` grid at `res` with origin (0, 0) and the given occupied boxes (cell ranges,
/// inclusive-exclusive).
pub fn grid(w: usize, h: usize, res: f64, boxes: &[(usize, usize, usize, usize)]) -> OccupancyGrid {
    let mut g = OccupancyGrid::filled(w, h, res, Pose2::new(0.0, 0.0, 0.0), FREE);
    for &(x0, y0, x1, y1) in boxes {
        for iy in y0..y1 {
            for ix in x0..x1 {
                g.set(ix as i64, iy as i64, OCCUPIED);
            }
        }
    }
    g
}

/// Blocked cells by brute force: the border, and every cell whose centre is closer than
/// `safety_m` to an obstacle cell's centre or to the virtual cells just outside the grid
/// (unknown counts as obstacle by default, and the outside is unknown).
pub fn brute_blocked(g: &OccupancyGrid, safety_m: f64) -> Vec<bool> {
    let (w, h) = (g.width as i64, g.height as i64);
    let limit = (safety_m / g.resolution).powi(2) - 1e-6;
    let mut obstacles = Vec::new();
    for iy in -1..=h {
        for ix in -1..=w {
            let outside = ix < 0 || iy < 0 || ix >= w || iy >= h;
            if outside || g.get(ix, iy) != Some(FREE) {
                obstacles.push((ix, iy));
            }
        }
    }
    let mut blocked = vec![false; (w * h) as usize];
    for iy in 0..h {
        for ix in 0..w {
            let border = ix == 0 || iy == 0 || ix == w - 1 || iy == h - 1;
            let near = obstacles.iter().any(|&(ox, oy)| (((ix - ox).pow(2) + (iy - oy).pow(2)) as f64) < limit);
            blocked[(iy * w + ix) as usize] = border || near;
        }
    }
    blocked
}

/// Exact 8-connected shortest path length (cells) between two cells by a plain Dijkstra with a
/// binary heap, diagonal steps not cutting blocked corners; None when unreachable.
pub fn dijkstra(blocked: &[bool], w: usize, start: (usize, usize), goal: (usize, usize)) -> Option<f64> {
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    let h = blocked.len() / w;
    let idx = |x: i64, y: i64| (y as usize) * w + x as usize;
    let free = |x: i64, y: i64| x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && !blocked[idx(x, y)];
    let mut dist = vec![f64::INFINITY; blocked.len()];
    let s = start.1 * w + start.0;
    dist[s] = 0.0;
    let mut heap = BinaryHeap::from([Item(0.0, s)]);
    while let Some(Item(d, c)) = heap.pop() {
        if d > dist[c] {
            continue;
        }
        if c == goal.1 * w + goal.0 {
            return Some(d);
        }
        let (x, y) = ((c % w) as i64, (c / w) as i64);
        for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
            let (nx, ny) = (x + dx, y + dy);
            if !free(nx, ny) {
                continue;
            }
            let diagonal = dx != 0 && dy != 0;
            if diagonal && !(free(x + dx, y) && free(x, y + dy)) {
                continue;
            }
            let nd = d + if diagonal { std::f64::consts::SQRT_2 } else { 1.0 };
            if nd < dist[idx(nx, ny)] {
                dist[idx(nx, ny)] = nd;
                heap.push(Item(nd, idx(nx, ny)));
            }
        }
    }
    None
}

/// A heap-allocated empty path (the payload is ~120 KB).
pub fn empty_path() -> Box<TimedPath> {
    Box::new(TimedPath::EMPTY)
}

/// Samples every segment of `path` at 1/20 of a cell and asserts no sample lies in a cell of
/// `blocked` (the brute-force inflation), nor off the grid.
pub fn assert_never_blocked(path: &TimedPath, g: &OccupancyGrid, blocked: &[bool]) {
    let pts = path.valid_points();
    for (k, seg) in pts.windows(2).enumerate() {
        let len = (seg[1].x - seg[0].x).hypot(seg[1].y - seg[0].y);
        let steps = ((len / g.resolution) * 20.0).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let u = s as f64 / steps as f64;
            let (x, y) = (seg[0].x + u * (seg[1].x - seg[0].x), seg[0].y + u * (seg[1].y - seg[0].y));
            let (ix, iy) = g.cell_of(x, y);
            assert!(g.get(ix, iy).is_some(), "segment {k} leaves the grid at ({x}, {y})");
            assert!(!blocked[iy as usize * g.width + ix as usize], "segment {k} touches inflated cell ({ix}, {iy}) at ({x:.4}, {y:.4})");
        }
    }
}

/// Polyline length of a path (m).
pub fn length(path: &TimedPath) -> f64 {
    path.valid_points().windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum()
}

/// A planner for `g` with safety `safety_m`.
pub fn planner(g: &OccupancyGrid, safety_m: f64) -> Planner {
    Planner::new(g, settings(safety_m)).unwrap()
}
