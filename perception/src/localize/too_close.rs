//! Too-close check, thesis §6 step 2: each beam's range against the robot outline seen from the
//! sensor (the "boundary scan"); more than `max_beams` beams closer than outline + margin stop the
//! robot.
//!
//! The outline is the stop zone of straight motion only. A turn in place swings the footprint's
//! corners out to 0.31 m from `base` (the axle's middle, the centre of the turn, thesis §2): the
//! depot's `box3` was touched by a robot turning in place with its centre 0.22 m from the box,
//! outside outline + margin. So the zone also holds, per beam and per direction, where the beam
//! leaves the footprint swept by a turn of up to [`TURN_HORIZON_RAD`] to the left (ω > 0) and
//! to the right, + the margin ("turn zones"). Something inside means that turn would touch it
//! within the horizon; the verdicts ([`TooCloseVerdict::turn_left_blocked`], `…_right_…`) go out
//! as `safety::flags::TURN_LEFT_BLOCKED` / `TURN_RIGHT_BLOCKED` and rt-loop refuses turns that
//! way, not straight motion, not the other way. A horizon rather than the whole circle of the
//! corners: a robot standing 0.12 m from a wall (the soak's start margin) may still turn.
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
    /// Beams with a measured range inside the left and the right turn zone (each a superset
    /// of `beams_inside`: the swept footprint contains the footprint).
    pub turn_beams_inside: [u32; 2],
    /// More than `max_beams` beams inside the left turn zone: refuse turns to the left (ω > 0).
    pub turn_left_blocked: bool,
    /// The same for turns to the right (ω < 0).
    pub turn_right_blocked: bool,
}

/// How far ahead a turn is checked (rad, 17°): more than the fast configuration's robot turns
/// between two verdicts and the cycle acting on one (ω ≤ 1.2 rad/s × 0.1 s scan period + 0.1 s
/// latency = 0.24 rad), so a turn is stopped before its swept footprint reaches what is there.
pub const TURN_HORIZON_RAD: f64 = 0.3;
/// Step of the sampled turn angles (rad, 0.5°): the swept footprint is the union of the
/// footprint turned by each; at 0.31 m the corners move 2.7 mm between samples.
const TURN_SAMPLE_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// The per-beam outline ranges for one scan geometry, computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct TooCloseZone {
    outline: Vec<f64>,
    /// Per beam: where it leaves the footprint swept by a left and by a right turn of up to
    /// [`TURN_HORIZON_RAD`] about `base`.
    turn: Vec<[f64; 2]>,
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
        // The footprint turned by β about `base` is the box in a frame turned by β: the beam's
        // origin and direction turned by −β, then the slab exit. Each turned box contains the
        // laser (it sits inside the footprint, near the axle), so their union is star-shaped
        // about it and the beam leaves the union at the largest of the exits.
        let samples = (TURN_HORIZON_RAD / TURN_SAMPLE_RAD).ceil() as usize;
        let turn = (0..beams)
            .map(|i| {
                let (s, c) = (base_from_laser.theta + scan.angle(i)).sin_cos();
                let exit = |beta: f64| {
                    let (sb, cb) = (-beta).sin_cos();
                    let (ox, oy) = (base_from_laser.x, base_from_laser.y);
                    exit_distance((cb * ox - sb * oy, sb * ox + cb * oy), (cb * c - sb * s, sb * c + cb * s), x_range, y_range)
                };
                let swept = |sign: f64| (0..=samples).map(|k| exit(sign * TURN_HORIZON_RAD * k as f64 / samples as f64)).fold(0.0, f64::max);
                [swept(1.0), swept(-1.0)]
            })
            .collect();
        TooCloseZone { outline, turn, margin: params.margin_m, max_beams: params.max_beams, min_range: self_hit_radius_m.max(DMIN_M) }
    }

    /// Outline range of each beam (m), the thesis's boundary scan without the margin.
    pub fn outline(&self) -> &[f64] {
        &self.outline
    }

    /// Per beam, where it leaves the footprint swept by a turn of up to [`TURN_HORIZON_RAD`]
    /// to the left and to the right (m), without the margin.
    pub fn turn_zones(&self) -> &[[f64; 2]] {
        &self.turn
    }

    /// Checks raw ranges (m, beam order as at construction; extra beams are ignored).
    pub fn check(&self, ranges: &[f64]) -> TooCloseVerdict {
        let mut beams_inside = 0u32;
        let mut turn_beams_inside = [0u32; 2];
        let mut nearest_m = f64::INFINITY;
        for ((&r, &outline), &turn) in ranges.iter().zip(&self.outline).zip(&self.turn) {
            if !r.is_finite() || r < self.min_range {
                continue;
            }
            nearest_m = nearest_m.min(r - outline);
            if r < outline + self.margin {
                beams_inside += 1;
            }
            for (count, zone) in turn_beams_inside.iter_mut().zip(turn) {
                if r < zone + self.margin {
                    *count += 1;
                }
            }
        }
        TooCloseVerdict {
            beams_inside,
            nearest_m,
            too_close: beams_inside > self.max_beams,
            turn_beams_inside,
            turn_left_blocked: turn_beams_inside[0] > self.max_beams,
            turn_right_blocked: turn_beams_inside[1] > self.max_beams,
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

