//! Obstacles that are not on the map: boxes and circles with a schedule (appear, disappear,
//! straight-line motion between waypoints), intersected analytically by rays and by the footprint.

/// The outline of an obstacle, centred on its position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A rectangle with half edge lengths along its own axes, rotated by `yaw` (rad).
    Box {
        /// Half length along the box's x (m).
        half_x: f64,
        /// Half length along the box's y (m).
        half_y: f64,
        /// Rotation (rad, counter-clockwise).
        yaw: f64,
    },
    /// A disc.
    Circle {
        /// Radius (m).
        radius: f64,
    },
}

/// One obstacle and its schedule (scenario time, s).
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name for messages.
    pub name: String,
    /// Outline.
    pub shape: Shape,
    /// `(t, x, y)`: centre at time t; linear in between, held before the first and after the last.
    pub waypoints: Vec<(f64, f64, f64)>,
    /// Present from this time on.
    pub appear_s: f64,
    /// Gone from this time on (`INFINITY`: never).
    pub disappear_s: f64,
}

impl Obstacle {
    /// The obstacle as placed at scenario time `t`, or `None` while it is absent.
    pub fn at(&self, t: f64) -> Option<Placed> {
        if t < self.appear_s || t >= self.disappear_s {
            return None;
        }
        let (cx, cy) = self.centre(t)?;
        Some(Placed { shape: self.shape, cx, cy })
    }

    /// Centre at time `t` (ignores the appear/disappear times).
    pub fn centre(&self, t: f64) -> Option<(f64, f64)> {
        let first = self.waypoints.first()?;
        if t <= first.0 {
            return Some((first.1, first.2));
        }
        for w in self.waypoints.windows(2) {
            let ((t0, x0, y0), (t1, x1, y1)) = (w[0], w[1]);
            if t < t1 {
                let a = (t - t0) / (t1 - t0);
                return Some((x0 + a * (x1 - x0), y0 + a * (y1 - y0)));
            }
        }
        self.waypoints.last().map(|&(_, x, y)| (x, y))
    }
}

/// An obstacle at one instant, in `map`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Outline.
    pub shape: Shape,
    /// Centre x (m).
    pub cx: f64,
    /// Centre y (m).
    pub cy: f64,
}

impl Placed {
    /// Distance along the unit ray (ox, oy) + t·(dx, dy) to the outline (0 when the origin is
    /// inside), or `None` when the ray misses.
    pub fn ray(&self, ox: f64, oy: f64, dx: f64, dy: f64) -> Option<f64> {
        let (rx, ry) = (ox - self.cx, oy - self.cy);
        match self.shape {
            Shape::Circle { radius } => {
                let b = rx * dx + ry * dy;
                let c = rx * rx + ry * ry - radius * radius;
                if c <= 0.0 {
                    return Some(0.0);
                }
                let disc = b * b - c;
                if disc < 0.0 || b > 0.0 {
                    return None;
                }
                Some(-b - disc.sqrt())
            }
            Shape::Box { half_x, half_y, yaw } => {
                // Slab test in the box's own frame.
                let (s, c) = yaw.sin_cos();
                let (lx, ly) = (c * rx + s * ry, -s * rx + c * ry);
                let (ldx, ldy) = (c * dx + s * dy, -s * dx + c * dy);
                let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
                for (o, d, h) in [(lx, ldx, half_x), (ly, ldy, half_y)] {
                    if d.abs() < 1e-15 {
                        if o.abs() > h {
                            return None;
                        }
                        continue;
                    }
                    let (t1, t2) = ((-h - o) / d, (h - o) / d);
                    t_near = t_near.max(t1.min(t2));
                    t_far = t_far.min(t1.max(t2));
                }
                if t_near > t_far || t_far < 0.0 {
                    return None;
                }
                Some(t_near.max(0.0))
            }
        }
    }

    /// The corners of a box (counter-clockwise), or `None` for a circle.
    pub fn corners(&self) -> Option<[(f64, f64); 4]> {
        let Shape::Box { half_x, half_y, yaw } = self.shape else { return None };
        let (s, c) = yaw.sin_cos();
        let at = |x: f64, y: f64| (self.cx + c * x - s * y, self.cy + s * x + c * y);
        Some([at(half_x, half_y), at(-half_x, half_y), at(-half_x, -half_y), at(half_x, -half_y)])
    }
}
