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
    /// Of those, the ones lying in true free space: more than half of the cell's area is true
    /// free (sampled at [`AREA_SAMPLES`] points per true cell width each way).
    pub built_occupied_in_free: usize,
    /// `built_occupied_in_free / built_occupied`.
    pub occupied_in_free: f64,
    /// Built occupied cells whose centre alone is in a true free cell (the figure until
    /// session 13, kept to compare): a built cell straddling a true wall face, half wall and
    /// half free, counts by which side of the face its centre rounds to. Aligned to a grid of
    /// half its size its centre is on a true cell corner, so this figure measures the phase of
    /// the two grids as much as the map: a map built from the true poses gave 2.7–3.5 % on
    /// two drives (`examples/map_error_walls.rs`).
    pub built_occupied_centre_in_free: usize,
    /// `built_occupied_centre_in_free / built_occupied`.
    pub occupied_centre_in_free: f64,
    /// Built occupied cells in true free space more than one built cell from any true occupied
    /// cell (misplaced or phantom walls rather than thick ones).
    pub built_occupied_in_free_far: usize,
    /// The tolerance used (built cells).
    pub tolerance_cells: f64,
}

/// Sample points per true cell width (each way) over a built cell's area when asking whether
/// most of it is true free: 2 puts a built cell of twice the true one on 4 × 4 points, a tie
/// exactly when a true wall face halves it.
pub const AREA_SAMPLES: usize = 2;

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
    // Sample points per built cell side: AREA_SAMPLES per true cell it spans.
    let samples = AREA_SAMPLES * (built.resolution / truth.resolution).ceil().max(1.0) as usize;
    let true_value = |bx: f64, by: f64| {
        let (x, y) = true_from_built.transform_point(bx, by);
        let (tx, ty) = truth.cell_of(x, y);
        truth.get(tx, ty)
    };
    let (mut built_occupied, mut in_free, mut centre_in_free, mut in_free_far) = (0, 0, 0, 0);
    for iy in 0..built.height as i64 {
        for ix in 0..built.width as i64 {
            if built.get(ix, iy) != Some(OCCUPIED) {
                continue;
            }
            let (bx, by) = built.cell_center(ix, iy);
            let Some(value) = true_value(bx, by) else { continue };
            built_occupied += 1;
            if value == FREE {
                centre_in_free += 1;
            }
            // The cell's area, sampled in the built grid's own axes (its origin may be turned).
            let (mut on_grid, mut free) = (0, 0);
            for sy in 0..samples {
                for sx in 0..samples {
                    let at = |i: i64, s: usize| (i as f64 + (s as f64 + 0.5) / samples as f64) * built.resolution;
                    let (px, py) = built.origin.transform_point(at(ix, sx), at(iy, sy));
                    if let Some(v) = true_value(px, py) {
                        on_grid += 1;
                        free += usize::from(v == FREE);
                    }
                }
            }
            if 2 * free > on_grid {
                in_free += 1;
                let (x, y) = true_from_built.transform_point(bx, by);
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
        built_occupied_centre_in_free: centre_in_free,
        occupied_centre_in_free: ratio(centre_in_free, built_occupied),
        built_occupied_in_free_far: in_free_far,
        tolerance_cells,
    }
}

/// Colours of [`diff_png`], one per kind of true-grid cell.
pub mod diff_colours {
    /// True wall surface with a built wall within the tolerance.
    pub const WALL_COVERED: [u8; 3] = [0, 0, 0];
    /// True wall surface with no built wall within the tolerance.
    pub const WALL_MISSED: [u8; 3] = [40, 90, 255];
    /// True wall interior (not counted).
    pub const WALL_INSIDE: [u8; 3] = [150, 150, 150];
    /// True free, built occupied within one built cell of a true wall (a thick or shifted wall).
    pub const FALSE_NEAR: [u8; 3] = [255, 150, 0];
    /// True free, built occupied farther from any true wall (a phantom or misplaced wall).
    pub const FALSE_FAR: [u8; 3] = [230, 0, 0];
    /// True free, built free.
    pub const FREE: [u8; 3] = [255, 255, 255];
    /// True free, built unknown (never seen).
    pub const FREE_UNSEEN: [u8; 3] = [255, 240, 170];
    /// True unknown.
    pub const UNKNOWN: [u8; 3] = [200, 200, 200];
}

/// A picture of where `built` and `truth` differ, drawn on the true grid (one pixel per true
/// cell, `scale`² pixels each, north up): the figures of [`compare`] made visible, so a doubled
/// wall in one region (a pose error there), a halo along every wall (a systematic offset) and
/// specks (noise) can be told apart. Colours: [`diff_colours`].
pub fn diff_png(built: &OccupancyGrid, truth: &OccupancyGrid, true_from_built: Pose2, tolerance_cells: f64, scale: usize) -> Result<Vec<u8>, String> {
    use diff_colours as c;
    let built_from_true = true_from_built.inverse();
    let radius = tolerance_cells * built.resolution;
    let reach = tolerance_cells.ceil() as i64 + 1;
    let near_steps = (built.resolution / truth.resolution).ceil() as i64 + 1;
    let occupied_near = |grid: &OccupancyGrid, (x, y): (f64, f64), r: f64, steps: i64| {
        let (cx, cy) = grid.cell_of(x, y);
        (-steps..=steps).any(|dy| (-steps..=steps).any(|dx| grid.get(cx + dx, cy + dy) == Some(OCCUPIED) && { let (px, py) = grid.cell_center(cx + dx, cy + dy); (px - x).hypot(py - y) <= r + 1e-9 }))
    };
    let scale = scale.max(1);
    let (w, h) = (truth.width * scale, truth.height * scale);
    let mut rgb = vec![0u8; w * h * 3];
    for iy in 0..truth.height as i64 {
        for ix in 0..truth.width as i64 {
            let (x, y) = truth.cell_center(ix, iy);
            let (bx, by) = built_from_true.transform_point(x, y);
            let (bix, biy) = built.cell_of(bx, by);
            let colour = match truth.get(ix, iy) {
                Some(OCCUPIED) => {
                    let faces_free = [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| truth.get(ix + dx, iy + dy) == Some(FREE));
                    if !faces_free {
                        c::WALL_INSIDE
                    } else if occupied_near(built, (bx, by), radius, reach) {
                        c::WALL_COVERED
                    } else {
                        c::WALL_MISSED
                    }
                }
                Some(FREE) => match built.get(bix, biy) {
                    Some(OCCUPIED) if occupied_near(truth, (x, y), built.resolution, near_steps) => c::FALSE_NEAR,
                    Some(OCCUPIED) => c::FALSE_FAR,
                    Some(FREE) => c::FREE,
                    _ => c::FREE_UNSEEN,
                },
                _ => c::UNKNOWN,
            };
            for sy in 0..scale {
                let row = (truth.height - 1 - iy as usize) * scale + sy;
                for sx in 0..scale {
                    let i = (row * w + ix as usize * scale + sx) * 3;
                    rgb[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    super::output::rgb_png(w, h, &rgb)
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
    fn a_built_cell_halved_by_a_true_wall_face_is_not_in_free_space_but_one_mostly_free_is() {
        let truth = room(0.01);
        // Built 2 cm cells one true cell (and a hair) off in x: the built wall cells along the
        // west face span true [−0.99, 1.01) cm, half wall and half free. Their centres lie a
        // hair on the free side, so the centre rule counts every one in free space.
        let halved = compare(&room(0.02), &truth, Pose2::new(0.0101, 0.0, 0.0), 2.0);
        assert!(halved.built_occupied_centre_in_free > 90, "{halved:?}");
        assert_eq!(halved.built_occupied_in_free, 0, "{halved:?}");
        assert_eq!(halved.wall_coverage, 1.0, "{halved:?}");
        // A cell and a half off: those cells are three quarters free and lie in free space.
        let mostly_free = compare(&room(0.02), &truth, Pose2::new(0.0151, 0.0, 0.0), 2.0);
        assert!(mostly_free.built_occupied_in_free > 90, "{mostly_free:?}");
        assert_eq!(mostly_free.built_occupied_in_free, mostly_free.built_occupied_centre_in_free, "{mostly_free:?}");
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

    /// Decodes `png` and counts pixels of `colour`.
    fn count(png: &[u8], colour: [u8; 3]) -> usize {
        let mut reader = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf[..info.buffer_size()].chunks(3).filter(|p| *p == colour).count()
    }

    #[test]
    fn the_diff_picture_shows_a_shifted_wall_and_none_for_the_truth() {
        let truth = room(0.01);
        let same = diff_png(&room(0.02), &truth, Pose2::default(), 2.0, 1).unwrap();
        assert_eq!(count(&same, diff_colours::FALSE_NEAR) + count(&same, diff_colours::FALSE_FAR), 0);
        assert_eq!(count(&same, diff_colours::WALL_MISSED), 0);
        assert!(count(&same, diff_colours::WALL_COVERED) > 700);
        let shifted = compare(&room(0.02), &truth, Pose2::new(0.1, 0.0, 0.0), 2.0);
        let png = diff_png(&room(0.02), &truth, Pose2::new(0.1, 0.0, 0.0), 2.0, 2).unwrap();
        // Each built 2 cm cell in true free space covers 2 × 2 true cells, drawn 2 × 2 each.
        let false_px = count(&png, diff_colours::FALSE_NEAR) + count(&png, diff_colours::FALSE_FAR);
        assert!(false_px > 0 && false_px <= shifted.built_occupied_in_free * 16, "{false_px} {shifted:?}");
        assert_eq!(count(&png, diff_colours::WALL_MISSED), 4 * (shifted.true_wall_cells - shifted.true_wall_covered));
    }
}
