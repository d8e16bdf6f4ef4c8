//! Too-close check, thesis §6 step 2: each beam's range against the robot outline seen from the
//! sensor (the "boundary scan"); more than `max_beams` beams closer than outline + margin stop the
//! robot.
//!
//! The outline is the stop zone of straight motion only. A turn in place (or on an arc tighter
//! than the margin covers, see rt-loop's state machine) sweeps the circle of the footprint's
//! corners about `base` (the axle's middle, thesis §2): the depot's `box3` was touched by a
//! turning robot whose centre stood 0.22 m from it, inside the 0.31 m the corners reach but
//! outside outline + margin. So the zone also measures each beam against that circle + margin
//! ("turn zone"); its verdict ([`TooCloseVerdict::turn_blocked`]) goes out as
//! `safety::flags::TURN_BLOCKED` and rt-loop refuses turns, not straight motion, under it.

use shared_types::config::perception::TooClose;
use shared_types::config::robot::Geometry;
use shared_types::Pose2;

use super::points::ScanGeometry;
use super::DMIN_M;

/// The verdict for one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TooCloseVerdict {
    /// Beams with a measured range below outline + margin.
    pub beams_inside: u32,
    /// Smallest range − outline over the measured beams (m; negative: inside the outline;
    /// +∞ when no beam measured anything).
    pub nearest_m: f64,
    /// `beams_inside > max_beams`: stop.
    pub too_close: bool,
    /// Beams with a measured range below the turn circle + margin (a superset of
    /// `beams_inside`: the circle contains the outline).
    pub turn_beams_inside: u32,
    /// `turn_beams_inside > max_beams`: a turn in place could touch something; refuse turns.
    pub turn_blocked: bool,
}

/// The per-beam outline ranges for one scan geometry, computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct TooCloseZone {
    outline: Vec<f64>,
    /// Per beam: where it leaves the circle the footprint's corners sweep about `base`.
    turn: Vec<f64>,
    margin: f64,
    max_beams: u32,
    min_range: f64,
}

impl TooCloseZone {
    /// The outline of the footprint (`geometry`, in `base`) along each of `beams` beams of a
    /// laser at `base_from_laser`. Ranges below `self_hit_radius_m` are self-hits (thesis §6
    /// step 3) and never count.
    pub fn new(
        footprint: &Geometry,
        base_from_laser: &Pose2,
        scan: &ScanGeometry,
        beams: usize,
        params: &TooClose,
        self_hit_radius_m: f64,
    ) -> TooCloseZone {
        let half_length = footprint.length_m / 2.0;
        let x_range = (footprint.footprint_center_x_m - half_length, footprint.footprint_center_x_m + half_length);
        let y_range = (-footprint.width_m / 2.0, footprint.width_m / 2.0);
        let outline = (0..beams)
            .map(|i| {
                let (s, c) = (base_from_laser.theta + scan.angle(i)).sin_cos();
                exit_distance((base_from_laser.x, base_from_laser.y), (c, s), x_range, y_range)
            })
            .collect();
        // The farthest footprint point from `base`, the centre of a turn in place: a corner.
        let reach = x_range.0.abs().max(x_range.1.abs()).hypot(footprint.width_m / 2.0);
        let turn = (0..beams)
            .map(|i| {
                let (s, c) = (base_from_laser.theta + scan.angle(i)).sin_cos();
                circle_exit((base_from_laser.x, base_from_laser.y), (c, s), reach)
            })
            .collect();
        TooCloseZone { outline, turn, margin: params.margin_m, max_beams: params.max_beams, min_range: self_hit_radius_m.max(DMIN_M) }
    }

    /// Outline range of each beam (m), the thesis's boundary scan without the margin.
    pub fn outline(&self) -> &[f64] {
        &self.outline
    }

    /// Turn-circle range of each beam (m), without the margin.
    pub fn turn_circle(&self) -> &[f64] {
        &self.turn
    }

    /// Checks raw ranges (m, beam order as at construction; extra beams are ignored).
    pub fn check(&self, ranges: &[f64]) -> TooCloseVerdict {
        let mut beams_inside = 0u32;
        let mut turn_beams_inside = 0u32;
        let mut nearest_m = f64::INFINITY;
        for ((&r, &outline), &turn) in ranges.iter().zip(&self.outline).zip(&self.turn) {
            if !r.is_finite() || r < self.min_range {
                continue;
            }
            nearest_m = nearest_m.min(r - outline);
            if r < outline + self.margin {
                beams_inside += 1;
            }
            if r < turn + self.margin {
                turn_beams_inside += 1;
            }
        }
        TooCloseVerdict {
            beams_inside,
            nearest_m,
            too_close: beams_inside > self.max_beams,
            turn_beams_inside,
            turn_blocked: turn_beams_inside > self.max_beams,
        }
    }
}

/// Distance along the ray from `origin` in unit direction `dir` to where it leaves the
/// axis-aligned box (slab method); 0 when the ray never meets the box ahead of the origin.
fn exit_distance(origin: (f64, f64), dir: (f64, f64), x: (f64, f64), y: (f64, f64)) -> f64 {
    let mut t_in = f64::NEG_INFINITY;
    let mut t_out = f64::INFINITY;
    for (o, d, (lo, hi)) in [(origin.0, dir.0, x), (origin.1, dir.1, y)] {
        if d.abs() < 1e-12 {
            if o < lo || o > hi {
                return 0.0;
            }
        } else {
            let (a, b) = ((lo - o) / d, (hi - o) / d);
            t_in = t_in.max(a.min(b));
            t_out = t_out.min(a.max(b));
        }
    }
    if t_out < t_in.max(0.0) {
        0.0
    } else {
        t_out
    }
}

/// Distance along the ray from `origin` in unit direction `dir` to where it leaves the circle of
/// `radius` about (0, 0); 0 when the ray never meets the circle ahead of the origin.
fn circle_exit(origin: (f64, f64), dir: (f64, f64), radius: f64) -> f64 {
    let b = origin.0 * dir.0 + origin.1 * dir.1;
    let c = origin.0 * origin.0 + origin.1 * origin.1 - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return 0.0;
    }
    (-b + disc.sqrt()).max(0.0)
}
