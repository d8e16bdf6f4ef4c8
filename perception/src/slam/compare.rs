//! A built map against the true one (issue 12's acceptance figures): how much of the true walls
//! the built map shows, and how much of what it calls occupied is in truth free. The two grids
//! may differ in resolution and origin; `true_from_built` aligns them (from the true start pose:
//! the built map's frame is the frame of its first scan's odometry).

use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

/// The figures of one comparison. Distances are in cells of the built map.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MapComparison {
    /// True occupied cells facing a true free cell (4-neighbours): the wall surfaces a laser
    /// can see; wall interiors are not counted.
    pub true_wall_cells: usize,
    /// Of those, the ones with a built occupied cell centre within `tolerance_cells`.
    pub true_wall_covered: usize,
    /// `true_wall_covered / true_wall_cells`.
    pub wall_coverage: f64,
    /// Built occupied cells whose centre lies on the true grid.
    pub built_occupied: usize,
    /// Of those, the ones whose centre is in a true free cell.
    pub built_occupied_in_free: usize,
    /// `built_occupied_in_free / built_occupied`.
    pub occupied_in_free: f64,
    /// Built occupied cells in true free space more than one built cell from any true occupied
    /// cell (misplaced or phantom walls rather than thick ones).
    pub built_occupied_in_free_far: usize,
    /// The tolerance used (built cells).
    pub tolerance_cells: f64,
}

/// Compares `built` with `truth`. `true_from_built` maps built-map coordinates into the true
/// map; `tolerance_cells` is the wall-coverage radius in built cells (the 2).
pub fn compare(built: &OccupancyGrid, truth: &OccupancyGrid, true_from_built: Pose2, tolerance_cells: f64) -> MapComparison {
    let built_from_true = true_from_built.inverse();
    let radius = tolerance_cells * built.resolution;
    let reach = tolerance_cells.ceil() as i64 + 1;
    let occupied_near = |grid: &OccupancyGrid, (x, y): (f64, f64), r: f64, steps: i64| {
        let (cx, cy) = grid.cell_of(x, y);
        (-steps..=steps).any(|dy| {
            (-steps..=steps).any(|dx| {
                grid.get(cx + dx, cy + dy) == Some(OCCUPIED) && {
                    let (px, py) = grid.cell_center(cx + dx, cy + dy);
                    (px - x).hypot(py - y) <= r + 1e-9
                }
            })
        })
    };
    let (mut true_wall_cells, mut true_wall_covered) = (0, 0);
    for iy in 0..truth.height as i64 {
        for ix in 0..truth.width as i64 {
            if truth.get(ix, iy) != Some(OCCUPIED) {
                continue;
            }
            let faces_free = [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| truth.get(ix + dx, iy + dy) == Some(FREE));
            if !faces_free {
                continue;
            }
            true_wall_cells += 1;
            let (x, y) = truth.cell_center(ix, iy);
            if occupied_near(built, built_from_true.transform_point(x, y), radius, reach) {
                true_wall_covered += 1;
            }
        }
    }
    let near_steps = (built.resolution / truth.resolution).ceil() as i64 + 1;
    let (mut built_occupied, mut in_free, mut in_free_far) = (0, 0, 0);
    for iy in 0..built.height as i64 {
        for ix in 0..built.width as i64 {
            if built.get(ix, iy) != Some(OCCUPIED) {
                continue;
            }
            let (bx, by) = built.cell_center(ix, iy);
            let (x, y) = true_from_built.transform_point(bx, by);
            let (tx, ty) = truth.cell_of(x, y);
            let Some(value) = truth.get(tx, ty) else { continue };
            built_occupied += 1;
            if value == FREE {
                in_free += 1;
                if !occupied_near(truth, (x, y), built.resolution, near_steps) {
                    in_free_far += 1;
                }
            }
        }
    }
    let ratio = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { 0.0 };
    MapComparison {
        true_wall_cells,
        true_wall_covered,
        wall_coverage: ratio(true_wall_covered, true_wall_cells),
        built_occupied,
        built_occupied_in_free: in_free,
        occupied_in_free: ratio(in_free, built_occupied),
        built_occupied_in_free_far: in_free_far,
        tolerance_cells,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::map::UNKNOWN;

    /// A 2 m square room at `res` with 10 cm walls, origin at (−0.1, −0.1).
    fn room(res: f64) -> OccupancyGrid {
        let n = (2.2 / res).round() as usize;
        let mut g = OccupancyGrid::filled(n, n, res, Pose2::new(-0.1, -0.1, 0.0), UNKNOWN);
        for iy in 0..n as i64 {
            for ix in 0..n as i64 {
                let (x, y) = g.cell_center(ix, iy);
                let wall = !(0.0..2.0).contains(&x) || !(0.0..2.0).contains(&y);
                g.set(ix, iy, if wall { OCCUPIED } else { FREE });
            }
        }
        g
    }

    #[test]
    fn the_truth_against_itself_and_coarser_copies_is_perfect() {
        let truth = room(0.01);
        let same = compare(&truth, &truth, Pose2::default(), 2.0);
        assert_eq!(same.wall_coverage, 1.0);
        assert_eq!(same.occupied_in_free, 0.0);
        let coarse = compare(&room(0.02), &truth, Pose2::default(), 2.0);
        assert_eq!(coarse.wall_coverage, 1.0);
        assert_eq!(coarse.built_occupied_in_free, 0);
    }

    #[test]
    fn a_shifted_map_loses_coverage_and_lands_walls_in_free_space() {
        let truth = room(0.01);
        // Built 10 cm off in x: the built walls lie in true free space, and the true walls
        // along y are farther than 2 cells (4 cm) from any built wall.
        let shifted = compare(&room(0.02), &truth, Pose2::new(0.1, 0.0, 0.0), 2.0);
        assert!(shifted.wall_coverage < 0.8, "{shifted:?}");
        assert!(shifted.occupied_in_free > 0.05, "{shifted:?}");
        assert!(shifted.built_occupied_in_free_far > 0, "{shifted:?}");
        // The same offset undone by the alignment is perfect again.
        let built_in_own_frame = {
            let mut g = room(0.02);
            g.origin = Pose2::new(-0.2, -0.1, 0.0);
            g
        };
        let aligned = compare(&built_in_own_frame, &truth, Pose2::new(0.1, 0.0, 0.0), 2.0);
        assert_eq!(aligned.wall_coverage, 1.0, "{aligned:?}");
        assert_eq!(aligned.built_occupied_in_free, 0);
    }

    #[test]
    fn an_empty_built_map_covers_nothing() {
        let truth = room(0.01);
        let mut empty = room(0.02);
        empty.cells.iter_mut().for_each(|c| *c = FREE);
        let c = compare(&empty, &truth, Pose2::default(), 2.0);
        assert_eq!(c.true_wall_covered, 0);
        assert_eq!(c.built_occupied, 0);
        assert_eq!(c.occupied_in_free, 0.0);
    }
}
