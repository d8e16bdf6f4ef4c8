//! The simulated world: the scenario's map (walls) plus scheduled obstacles, queried by the lidar
//! (rays) and by the ground truth (footprint clearance and contact).

mod field;
mod footprint;
mod obstacle;

use shared_types::config::robot::Geometry;
use shared_types::map::{OccupancyGrid, FREE};
use shared_types::Pose2;

pub use field::DistanceField;
pub use footprint::Footprint;
pub use obstacle::{Obstacle, Placed, Shape};

/// Spacing of the outline samples checked against the wall grid (m); about a cell.
const FOOTPRINT_SAMPLE_M: f64 = 0.01;
/// Spacing of the interior samples (m). Moving continuously, the body meets a wall at its
/// outline first; the interior only matters for placed poses, so it is sampled coarser.
const INTERIOR_SAMPLE_M: f64 = 0.02;

/// Map, obstacles and the robot's outline.
#[derive(Debug, Clone)]
pub struct World {
    grid: OccupancyGrid,
    field: DistanceField,
    grid_from_map: Pose2,
    obstacles: Vec<Obstacle>,
    footprint: Footprint,
}

impl World {
    /// Builds the distance field of the walls (allocates; done once at load).
    pub fn new(grid: OccupancyGrid, obstacles: Vec<Obstacle>, geometry: &Geometry) -> World {
        let field = DistanceField::new(&grid);
        let grid_from_map = grid.origin.inverse();
        World { grid, field, grid_from_map, obstacles, footprint: Footprint::new(geometry) }
    }

    /// The wall map.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The scheduled obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The robot outline.
    pub fn footprint(&self) -> &Footprint {
        &self.footprint
    }

    /// Obstacles present at scenario time `t`.
    pub fn placed_at(&self, t: f64) -> impl Iterator<Item = (&Obstacle, Placed)> + '_ {
        self.obstacles.iter().filter_map(move |o| o.at(t).map(|p| (o, p)))
    }

    /// Range from `(x, y)` in `map` along heading `angle` to the nearest wall or obstacle present
    /// at time `t`, or `None` when nothing lies within `max_range`.
    pub fn cast(&self, x: f64, y: f64, angle: f64, t: f64, max_range: f64) -> Option<f64> {
        let (dy, dx) = angle.sin_cos();
        let (gx, gy) = self.grid_from_map.transform_point(x, y);
        let (gs, gc) = self.grid_from_map.theta.sin_cos();
        let (gdx, gdy) = (gc * dx - gs * dy, gs * dx + gc * dy);
        let mut best = self.field.cast(gx, gy, gdx, gdy, max_range);
        for o in &self.obstacles {
            if let Some(p) = o.at(t) {
                if let Some(r) = p.ray(x, y, dx, dy) {
                    best = Some(best.map_or(r, |b| b.min(r)));
                }
            }
        }
        best.filter(|&r| r <= max_range)
    }

    /// Clearance of the footprint at `map_from_base` and time `t`: distance to the nearest wall
    /// or obstacle (m, 0 when touching). Walls are known to about one cell, obstacles exactly.
    pub fn clearance(&self, map_from_base: Pose2, t: f64) -> f64 {
        let mut best = self.wall_clearance(map_from_base);
        for (_, p) in self.placed_at(t) {
            best = best.min(self.footprint.distance_to(map_from_base, &p));
        }
        best
    }

    fn wall_clearance(&self, map_from_base: Pose2) -> f64 {
        let inside_wall = self.footprint.samples(map_from_base, INTERIOR_SAMPLE_M).any(|(x, y)| {
            let (gx, gy) = self.grid_from_map.transform_point(x, y);
            self.field.occupied_at(gx, gy).unwrap_or(true)
        });
        if inside_wall {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for (x, y) in self.footprint.outline(map_from_base, FOOTPRINT_SAMPLE_M) {
            let (gx, gy) = self.grid_from_map.transform_point(x, y);
            // Off the map counts as touching: the robot has left the world.
            let c = self.field.clearance_at(gx, gy).unwrap_or(0.0);
            best = best.min(c);
            if best <= 0.0 {
                return 0.0;
            }
        }
        best
    }

    /// What the footprint at `map_from_base` overlaps at time `t` (a wall, the map's edge or a
    /// named obstacle), or `None` when it is clear.
    pub fn footprint_blocked(&self, map_from_base: Pose2, t: f64) -> Option<String> {
        if self.wall_clearance(map_from_base) <= 0.0 {
            return Some("a wall of the map (or leaves the map)".to_string());
        }
        self.placed_at(t)
            .find(|(_, p)| self.footprint.distance_to(map_from_base, p) <= 0.0)
            .map(|(o, _)| format!("obstacle `{}`", o.name))
    }

    /// True when the footprint lies entirely on known-free cells and touches nothing at time `t`
    /// (for placing the robot at random poses).
    pub fn footprint_free(&self, map_from_base: Pose2, t: f64) -> bool {
        let all_free = self.footprint.samples(map_from_base, FOOTPRINT_SAMPLE_M).all(|(x, y)| {
            let (ix, iy) = self.grid.cell_of(x, y);
            self.grid.get(ix, iy) == Some(FREE)
        });
        all_free && self.footprint_blocked(map_from_base, t).is_none()
    }
}
