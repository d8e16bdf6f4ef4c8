//! The robot's footprint (robot.toml `[geometry]`, thesis §1) as a rectangle in `map`, and its
//! distance to obstacles (exact, convex polygon / disc geometry).

use shared_types::config::robot::Geometry;
use shared_types::Pose2;

use super::obstacle::{Placed, Shape};

/// The footprint rectangle in `base`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Centre x in `base` (m).
    pub center_x: f64,
    /// Half length (m).
    pub half_length: f64,
    /// Half width (m).
    pub half_width: f64,
}

impl Footprint {
    /// From the robot's geometry.
    pub fn new(geometry: &Geometry) -> Footprint {
        Footprint { center_x: geometry.footprint_center_x_m, half_length: geometry.length_m / 2.0, half_width: geometry.width_m / 2.0 }
    }

    /// Corners in `map` for `map_from_base`, counter-clockwise.
    pub fn corners(&self, map_from_base: Pose2) -> [(f64, f64); 4] {
        let (c, l, w) = (self.center_x, self.half_length, self.half_width);
        [(c + l, w), (c - l, w), (c - l, -w), (c + l, -w)].map(|(x, y)| map_from_base.transform_point(x, y))
    }

    /// Points on the outline, about `spacing` apart, in `map`.
    pub fn outline(&self, map_from_base: Pose2, spacing: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let corners = self.corners(map_from_base);
        (0..4).flat_map(move |i| {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            let n = (((b.0 - a.0).hypot(b.1 - a.1) / spacing).ceil() as usize).max(1);
            (0..n).map(move |k| {
                let f = k as f64 / n as f64;
                (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
            })
        })
    }

    /// Points on the outline and inside, about `spacing` apart, in `map`.
    pub fn samples(&self, map_from_base: Pose2, spacing: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let nx = ((2.0 * self.half_length / spacing).ceil() as usize).max(1);
        let ny = ((2.0 * self.half_width / spacing).ceil() as usize).max(1);
        (0..=nx).flat_map(move |i| {
            (0..=ny).map(move |j| {
                let x = self.center_x - self.half_length + 2.0 * self.half_length * i as f64 / nx as f64;
                let y = -self.half_width + 2.0 * self.half_width * j as f64 / ny as f64;
                map_from_base.transform_point(x, y)
            })
        })
    }

    /// Distance between the footprint at `map_from_base` and obstacle `o` (0 when they overlap).
    pub fn distance_to(&self, map_from_base: Pose2, o: &Placed) -> f64 {
        let body = self.corners(map_from_base);
        match (o.shape, o.corners()) {
            (Shape::Circle { radius }, _) => (polygon_point_distance(&body, (o.cx, o.cy)) - radius).max(0.0),
            (_, Some(other)) => polygon_distance(&body, &other),
            (_, None) => 0.0,
        }
    }
}

/// Distance from point `p` to convex polygon `poly` (counter-clockwise); 0 inside.
fn polygon_point_distance(poly: &[(f64, f64); 4], p: (f64, f64)) -> f64 {
    if contains(poly, p) {
        return 0.0;
    }
    (0..4).map(|i| segment_point_distance(poly[i], poly[(i + 1) % 4], p)).fold(f64::INFINITY, f64::min)
}

/// Distance between two convex quadrilaterals (counter-clockwise); 0 when they overlap.
fn polygon_distance(a: &[(f64, f64); 4], b: &[(f64, f64); 4]) -> f64 {
    if a.iter().any(|&p| contains(b, p)) || b.iter().any(|&p| contains(a, p)) || edges_cross(a, b) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for i in 0..4 {
        for j in 0..4 {
            best = best.min(segment_point_distance(b[j], b[(j + 1) % 4], a[i]));
            best = best.min(segment_point_distance(a[j], a[(j + 1) % 4], b[i]));
        }
    }
    best
}

fn cross(o: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

fn contains(poly: &[(f64, f64); 4], p: (f64, f64)) -> bool {
    (0..4).all(|i| cross(poly[i], poly[(i + 1) % 4], p) >= 0.0)
}

fn edges_cross(a: &[(f64, f64); 4], b: &[(f64, f64); 4]) -> bool {
    (0..4).any(|i| {
        (0..4).any(|j| {
            let (p1, p2, q1, q2) = (a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4]);
            cross(p1, p2, q1) * cross(p1, p2, q2) < 0.0 && cross(q1, q2, p1) * cross(q1, q2, p2) < 0.0
        })
    })
}

fn segment_point_distance(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> f64 {
    let (abx, aby) = (b.0 - a.0, b.1 - a.1);
    let len2 = abx * abx + aby * aby;
    let t = if len2 > 0.0 { (((p.0 - a.0) * abx + (p.1 - a.1) * aby) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((a.0 + t * abx - p.0).powi(2) + (a.1 + t * aby - p.1).powi(2)).sqrt()
}
