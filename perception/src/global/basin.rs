//! Where to start the refinement of a search match (issue 13). The branch-and-bound search
//! returns a lattice pose: a cell centre of the search grid and one of its headings, scored on
//! the likelihood grid whose best points sit up to half a cell into the walls. The true pose can
//! lie a cell and more than half an angle step away, and on the depot's shelves the ICP and the
//! sub-cell least squares both have a local minimum per wall cell (thesis §6.6): from the search's
//! pose they settled 6–11 cm and up to 1.1° off the truth, which the gate rightly rejected, while
//! a start within a few centimetres of the truth settles on it.
//!
//! So the lattice around the match is scored again on the exact, interpolated distance field
//! (truncated squared distance of every filtered point, not the thinned search points and not the
//! max-pyramid's upper bound), at half the search's cell and half its angle step; the best few
//! lattice poses, pairwise distinct, are polished by the sub-cell least squares and become the
//! ICP's starts. Every start still goes through the gate, and the claim still has to beat every
//! other accepted refinement ([`super::refinement`]): more starts find the basin the truth lies
//! in, they do not make a doubtful match look good.

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

use crate::correlative::{DistanceField, SubCell};

/// The lattice spans `span_cells` search cells each way (±1 for a full scan: the search pose's
/// cell and its neighbours; more for a few-point scan, whose peak is broad) …
/// … in steps of this fraction of a cell …
const STEP_CELLS: f64 = 0.5;
/// … and in heading ±1 angle step of the search, in half steps.
const SPAN_STEPS: f64 = 1.0;
/// At most this many lattice poses are polished and handed to the ICP.
const STARTS: usize = 3;
/// Two starts closer than this fraction of a cell (and of an angle step) are one basin.
const SAME_FRACTION: f64 = 0.4;

/// Up to [`STARTS`] sub-cell poses near `search` (a lattice pose of a search with `cell_m` cells
/// and `angle_step_rad` headings), best field cost first; each is the sub-cell least squares
/// (points within `inlier_m` of a wall, `iterations` steps) from one of the best lattice poses.
#[allow(clippy::too_many_arguments)] // the search's lattice and the least squares' settings
pub(super) fn starts(field: &DistanceField, points_in_base: &[[f64; 2]], search: Pose2, cell_m: f64, angle_step_rad: f64, span_cells: f64, inlier_m: f64, iterations: usize) -> Vec<SubCell> {
    let tau2 = inlier_m * inlier_m;
    let n = (span_cells / STEP_CELLS).round() as i32;
    let dxy = STEP_CELLS * cell_m;
    let dth = 0.5 * angle_step_rad;
    let turns = if angle_step_rad > 0.0 { (SPAN_STEPS / 0.5).round() as i32 } else { 0 };
    let mut lattice = Vec::with_capacity(((2 * n + 1) * (2 * n + 1) * (2 * turns + 1)) as usize);
    for it in -turns..=turns {
        for ix in -n..=n {
            for iy in -n..=n {
                let pose = Pose2::new(search.x + f64::from(ix) * dxy, search.y + f64::from(iy) * dxy, wrap_angle(search.theta + f64::from(it) * dth));
                lattice.push((cost(field, points_in_base, pose, tau2), pose));
            }
        }
    }
    lattice.sort_by(|a, b| a.0.total_cmp(&b.0));
    let same = |a: &Pose2, b: &Pose2| a.distance_to(b) < SAME_FRACTION * cell_m && wrap_angle(a.theta - b.theta).abs() <= SAME_FRACTION * angle_step_rad.max(1e-9);
    let mut picked: Vec<Pose2> = Vec::with_capacity(STARTS);
    for (_, pose) in lattice {
        if picked.len() == STARTS {
            break;
        }
        if !picked.iter().any(|p| same(p, &pose)) {
            picked.push(pose);
        }
    }
    let mut out: Vec<(f64, SubCell)> = Vec::with_capacity(STARTS);
    for pose in picked {
        let polished = field.refine(points_in_base, pose, inlier_m, iterations);
        if !out.iter().any(|(_, s)| same(&s.pose, &polished.pose)) {
            out.push((cost(field, points_in_base, polished.pose, tau2), polished));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.into_iter().map(|(_, s)| s).collect()
}

/// Mean of `min(d², τ²)` over the points, `d` the field's signed distance at `pose ∘ p` (m²);
/// a point off the field counts as τ².
fn cost(field: &DistanceField, points_in_base: &[[f64; 2]], pose: Pose2, tau2: f64) -> f64 {
    if points_in_base.is_empty() {
        return f64::INFINITY;
    }
    let sum: f64 = points_in_base
        .iter()
        .map(|p| {
            let (x, y) = pose.transform_point(p[0], p[1]);
            field.sample(x, y).map_or(tau2, |(d, _)| (d * d).min(tau2))
        })
        .sum();
    sum / points_in_base.len() as f64
}
