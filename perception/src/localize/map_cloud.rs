//! The map cloud, thesis §5: occupied cells that border free space. Each point sits on the
//! middle of the cell edge facing the free neighbour — where the laser actually hits the
//! obstacle — not the cell centre, which would bias ICP by half a cell (~5 mm at 1 cm). Each
//! point carries its edge (normal and extent), so matching measures to the wall itself, which on
//! a 5 cm ROS map is what keeps the match sub-cell (issue 18). Only edges facing free cells are
//! walls: an occupied cell beside an unknown one neither attracts nor repels a match.

use shared_types::map::OccupancyGrid;

use super::{Cloud, LocalizeError};

fn is_occupied(value: i8) -> bool {
    value > 50
}

fn is_free(value: i8) -> bool {
    (0..50).contains(&value)
}

/// One point (in `map`, m) per occupied-cell edge shared with a free 4-neighbour.
pub fn map_edge_points(grid: &OccupancyGrid) -> Vec<[f64; 2]> {
    map_edges(grid).0
}

/// Edge midpoints, unit normals (towards the free cell) and half-edges, all in `map`.
type Edges = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<[f64; 2]>);

fn map_edges(grid: &OccupancyGrid) -> Edges {
    let res = grid.resolution;
    let (s, c) = grid.origin.theta.sin_cos();
    let rotate = |v: (f64, f64)| [c * v.0 - s * v.1, s * v.0 + c * v.1];
    let (mut points, mut normals, mut halves) = (Vec::new(), Vec::new(), Vec::new());
    // (neighbour offset, edge midpoint in cell units from the cell's lower-left corner)
    const EDGES: [((i64, i64), (f64, f64)); 4] =
        [((1, 0), (1.0, 0.5)), ((-1, 0), (0.0, 0.5)), ((0, 1), (0.5, 1.0)), ((0, -1), (0.5, 0.0))];
    for iy in 0..grid.height as i64 {
        for ix in 0..grid.width as i64 {
            if !grid.get(ix, iy).is_some_and(is_occupied) {
                continue;
            }
            for ((dx, dy), (ex, ey)) in EDGES {
                if grid.get(ix + dx, iy + dy).is_some_and(is_free) {
                    let (x, y) = grid.origin.transform_point((ix as f64 + ex) * res, (iy as f64 + ey) * res);
                    points.push([x, y]);
                    normals.push(rotate((dx as f64, dy as f64)));
                    halves.push(rotate((dy.abs() as f64 * res / 2.0, dx.abs() as f64 * res / 2.0)));
                }
            }
        }
    }
    (points, normals, halves)
}

/// The map cloud with its k-d tree and wall segments, built once per map.
pub fn map_cloud(grid: &OccupancyGrid) -> Result<Cloud, LocalizeError> {
    let (points, normals, halves) = map_edges(grid);
    Cloud::with_segments(points, normals, halves, "map")
}
