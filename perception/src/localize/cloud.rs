//! A point cloud with its k-d tree and surface normals: the target of every nearest-neighbour
//! query in localisation (the map cloud, thesis §5, and the previous scan, thesis §6.5).

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::LocalizeError;

/// Neighbours within this radius (m) shape a point's normal; 5 cm spans ~5 map cells or ~3
/// reduced scan points, enough to see a wall's direction without rounding off corners.
const NORMAL_RADIUS_M: f64 = 0.05;

/// Points (m) in one frame, indexed once for nearest-neighbour queries (kiddo `ImmutableKdTree`).
pub struct Cloud {
    points: Vec<[f64; 2]>,
    normals: Vec<[f64; 2]>,
    tree: ImmutableKdTree<f64, 2>,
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
        let mut cloud = Cloud { normals: Vec::with_capacity(points.len()), points, tree };
        cloud.normals = (0..cloud.points.len()).map(|i| cloud.normal_at(i)).collect();
        Ok(cloud)
    }

    /// A cloud for distance queries only: every normal is (0, 0), which the degeneracy test
    /// reads as "constrains nothing". Saves the neighbourhood search per point.
    pub fn without_normals(points: Vec<[f64; 2]>, what: &'static str) -> Result<Cloud, LocalizeError> {
        let tree = Self::tree(&points, what)?;
        Ok(Cloud { normals: vec![[0.0, 0.0]; points.len()], points, tree })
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

    /// Distance (m) to the nearest point.
    pub fn distance(&self, query: [f64; 2]) -> f64 {
        self.nearest(query).1.sqrt()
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
