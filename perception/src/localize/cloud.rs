//! A point cloud with its k-d tree and surface normals: the target of every nearest-neighbour
//! query in localisation (the map cloud, thesis §5, and the previous scan, thesis §6.5).
//!
//! A map cloud may also carry wall segments: each point is then the middle of one cell edge
//! between an occupied and a free cell, and [`Cloud::closest`] measures to the edge itself, not
//! to its midpoint. On a 5 cm grid the midpoints are 5 cm apart, so a point-to-midpoint distance
//! is off by up to 2.5 cm along the wall; the edge is the wall the laser hits (issue 18).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::segment_grid::SegmentGrid;
use super::LocalizeError;

/// Neighbours within this radius (m) shape a point's normal; 5 cm spans ~5 map cells or ~3
/// reduced scan points, enough to see a wall's direction without rounding off corners.
const NORMAL_RADIUS_M: f64 = 0.05;

/// Points (m) in one frame, indexed once for nearest-neighbour queries (kiddo `ImmutableKdTree`).
pub struct Cloud {
    points: Vec<[f64; 2]>,
    normals: Vec<[f64; 2]>,
    /// Half of each point's wall segment (m, along the wall); empty for a plain point cloud.
    half_segments: Vec<[f64; 2]>,
    tree: ImmutableKdTree<f64, 2>,
    /// The segments that can be nearest, per cell near a wall (segment clouds only).
    lookup: Option<SegmentGrid>,
}

/// Edges whose midpoints are searched per query: the nearest edge's midpoint is within half a
/// cell of the nearest midpoint, and at a corner up to three edges compete.
const SEGMENT_CANDIDATES: usize = 4;

/// The closest point of a cloud to a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// The closest point: on a wall segment, or the nearest cloud point.
    pub point: [f64; 2],
    /// Unit normal to use for a point-to-line residual (the wall's normal, or the direction to
    /// a segment's end; (0, 0) when unknown).
    pub normal: [f64; 2],
    /// Squared distance (m²).
    pub d2: f64,
}

impl std::fmt::Debug for Cloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cloud").field("points", &self.points.len()).finish_non_exhaustive()
    }
}

impl Cloud {
    /// Builds the tree and the normals. `what` names the cloud in errors ("map", "previous scan").
    pub fn new(points: Vec<[f64; 2]>, what: &'static str) -> Result<Cloud, LocalizeError> {
        let tree = Self::tree(&points, what)?;
        let mut cloud = Cloud { normals: Vec::with_capacity(points.len()), half_segments: Vec::new(), points, tree, lookup: None };
        cloud.normals = (0..cloud.points.len()).map(|i| cloud.normal_at(i)).collect();
        Ok(cloud)
    }

    /// A cloud for distance queries only: every normal is (0, 0), which the degeneracy test
    /// reads as "constrains nothing". Saves the neighbourhood search per point.
    pub fn without_normals(points: Vec<[f64; 2]>, what: &'static str) -> Result<Cloud, LocalizeError> {
        let tree = Self::tree(&points, what)?;
        Ok(Cloud { normals: vec![[0.0, 0.0]; points.len()], half_segments: Vec::new(), points, tree, lookup: None })
    }

    /// A cloud of wall segments: midpoint `points[i]`, unit `normals[i]`, and `half_segments[i]`
    /// from the midpoint to one end. The three vectors must have the same length.
    pub fn with_segments(points: Vec<[f64; 2]>, normals: Vec<[f64; 2]>, half_segments: Vec<[f64; 2]>, what: &'static str) -> Result<Cloud, LocalizeError> {
        if normals.len() != points.len() || half_segments.len() != points.len() {
            return Err(LocalizeError::BadParameter { name: "cloud segments", reason: format!("{} points, {} normals, {} segments", points.len(), normals.len(), half_segments.len()) });
        }
        let tree = Self::tree(&points, what)?;
        let lookup = SegmentGrid::new(&points, &half_segments);
        Ok(Cloud { points, normals, half_segments, tree, lookup })
    }

    /// True when the points are wall-segment midpoints.
    pub fn has_segments(&self) -> bool {
        !self.half_segments.is_empty()
    }

    /// The closest point of the cloud to `query`: on the nearest wall segment for a segment
    /// cloud, otherwise the nearest point with its normal.
    pub fn closest(&self, query: [f64; 2]) -> Closest {
        if !self.has_segments() {
            let (i, d2) = self.nearest(query);
            return Closest { point: self.points[i], normal: self.normals[i], d2 };
        }
        if let Some(candidates) = self.lookup.as_ref().and_then(|l| l.candidates(query)) {
            return self.nearest_candidate(query, candidates);
        }
        self.closest_by_tree(query)
    }

    /// [`Cloud::closest`] when it is at most `max_m` away, else `None`, which a segment cloud
    /// answers from its lookup table alone for a query it knows to be farther (issue 18, speed:
    /// far queries went to the k-d tree, a sixth of a perturbed depot scan's instructions, for
    /// ICP correspondences, costs and obstacle tests that discard them anyway). `Some` exactly
    /// when [`Cloud::closest`]'s `d2 <= max_m * max_m`.
    #[inline]
    pub fn closest_within(&self, query: [f64; 2], max_m: f64) -> Option<Closest> {
        let c = match self.lookup.as_ref() {
            Some(lookup) => match lookup.candidates(query) {
                Some(candidates) => self.nearest_candidate(query, candidates),
                None if max_m <= lookup.far_bound_m() => return None,
                None => self.closest_by_tree(query),
            },
            None => self.closest(query),
        };
        (c.d2 <= max_m * max_m).then_some(c)
    }

    /// Near a wall: the exact nearest segment among the cell's few candidates.
    #[inline]
    fn nearest_candidate(&self, query: [f64; 2], candidates: &[u32]) -> Closest {
        let (mut best_i, mut best_d2) = (candidates[0] as usize, f64::INFINITY);
        for &i in candidates {
            let i = i as usize;
            let d2 = segment_d2(query, self.points[i], self.half_segments[i]);
            if d2 < best_d2 {
                (best_i, best_d2) = (i, d2);
            }
        }
        closest_on_segment(query, self.points[best_i], self.half_segments[best_i], self.normals[best_i])
    }

    /// The nearest of the segments of the [`SEGMENT_CANDIDATES`] midpoints nearest `query`.
    fn closest_by_tree(&self, query: [f64; 2]) -> Closest {
        let mut best = Closest { point: query, normal: [0.0, 0.0], d2: f64::INFINITY };
        let n = NonZeroUsize::new(SEGMENT_CANDIDATES).unwrap_or(NonZeroUsize::MIN);
        for nb in self.tree.query(&query).nearest_n::<SquaredEuclidean<f64>>(n).execute() {
            let i = nb.item as usize;
            let c = closest_on_segment(query, self.points[i], self.half_segments[i], self.normals[i]);
            if c.d2 < best.d2 {
                best = c;
            }
        }
        best
    }

    /// Squared distance (m²) to the cloud: to the nearest segment for a segment cloud.
    pub fn distance2(&self, query: [f64; 2]) -> f64 {
        if self.has_segments() {
            self.closest(query).d2
        } else {
            self.nearest(query).1
        }
    }

    fn tree(points: &[[f64; 2]], what: &'static str) -> Result<ImmutableKdTree<f64, 2>, LocalizeError> {
        if points.is_empty() {
            return Err(LocalizeError::EmptyCloud { what });
        }
        if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(LocalizeError::NonFinitePoint { what, index: i });
        }
        ImmutableKdTree::<f64, 2>::new_from_slice(points).map_err(|e| LocalizeError::KdTree { what, reason: e.to_string() })
    }

    /// Half of each point's wall segment, from the midpoint to one end (m); empty for a plain
    /// point cloud.
    pub fn half_segments(&self) -> &[[f64; 2]] {
        &self.half_segments
    }

    /// The points.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Unit normal of each point (sign arbitrary): the minor axis of its neighbourhood.
    pub fn normals(&self) -> &[[f64; 2]] {
        &self.normals
    }

    /// Index and squared distance of the nearest point.
    pub fn nearest(&self, query: [f64; 2]) -> (usize, f64) {
        let nn = self.tree.query(&query).nearest_one::<SquaredEuclidean<f64>>().execute();
        (nn.item as usize, nn.distance)
    }

    /// Distance (m) to the nearest point (segment, for a segment cloud).
    pub fn distance(&self, query: [f64; 2]) -> f64 {
        self.distance2(query).sqrt()
    }

    /// Principal-component normal over the neighbours within [`NORMAL_RADIUS_M`]; an isolated
    /// point gets (0, 0), which then adds nothing to the degeneracy test.
    fn normal_at(&self, i: usize) -> [f64; 2] {
        let p = self.points[i];
        let near = self.tree.query(&p).within::<SquaredEuclidean<f64>>(NORMAL_RADIUS_M * NORMAL_RADIUS_M).unsorted().execute();
        if near.len() < 2 {
            return [0.0, 0.0];
        }
        let n = near.len() as f64;
        let (mut mx, mut my) = (0.0, 0.0);
        for nb in &near {
            let q = self.points[nb.item as usize];
            mx += q[0];
            my += q[1];
        }
        mx /= n;
        my /= n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for nb in &near {
            let q = self.points[nb.item as usize];
            let (dx, dy) = (q[0] - mx, q[1] - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // Major axis angle of the 2×2 scatter matrix; the normal is perpendicular to it.
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        [-angle.sin(), angle.cos()]
    }
}

/// Squared distance from `q` to the segment `mid ± half`: [`closest_on_segment`]'s `d2`, with
/// the same arithmetic, so the choice among candidates is the same.
#[inline]
fn segment_d2(q: [f64; 2], mid: [f64; 2], half: [f64; 2]) -> f64 {
    let (dx, dy) = (q[0] - mid[0], q[1] - mid[1]);
    let h2 = half[0] * half[0] + half[1] * half[1];
    let t = if h2 > 0.0 { ((dx * half[0] + dy * half[1]) / h2).clamp(-1.0, 1.0) } else { 0.0 };
    let point = [mid[0] + t * half[0], mid[1] + t * half[1]];
    let (rx, ry) = (q[0] - point[0], q[1] - point[1]);
    rx * rx + ry * ry
}

/// The point of segment `mid ± half` closest to `q`. Inside the segment the residual is along the
/// wall normal; beyond an end it points from the end (a corner of the staircase) to `q`.
fn closest_on_segment(q: [f64; 2], mid: [f64; 2], half: [f64; 2], normal: [f64; 2]) -> Closest {
    let (dx, dy) = (q[0] - mid[0], q[1] - mid[1]);
    let h2 = half[0] * half[0] + half[1] * half[1];
    let t = if h2 > 0.0 { ((dx * half[0] + dy * half[1]) / h2).clamp(-1.0, 1.0) } else { 0.0 };
    let point = [mid[0] + t * half[0], mid[1] + t * half[1]];
    let (rx, ry) = (q[0] - point[0], q[1] - point[1]);
    let d2 = rx * rx + ry * ry;
    let normal = if t.abs() < 1.0 || d2 < 1e-12 {
        normal
    } else {
        let d = d2.sqrt();
        [rx / d, ry / d]
    };
    Closest { point, normal, d2 }
}
