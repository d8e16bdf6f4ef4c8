//! The time law: when the set point passes each path point.
//!
//! The thesis (§7) drove at one speed, t_i = t_{i−1} + |p_i − p_{i−1}| / v_lim, and its outlook
//! (§10) asked for speed varying along the path: fast on straights, slow in curves and near
//! objects. Here each point gets a speed cap from v_max, the clearance, the curvature
//! (ω = κ·v ≤ ω_max; differential-drive wheel speed |v| + |ω|·B1/2 ≤ the wheel limit, thesis §1)
//! and the curvature change (α ≈ Δκ·v²/Δs ≤ α_max); a forward and a backward pass bound the
//! acceleration (v_{i+1}² ≤ v_i² + 2·a_max·Δs), starting and ending at rest; between points the
//! speed changes at constant acceleration. The caps use the continuous model, so the discrete
//! rates the follower will see are then measured exactly and any excess is removed, first
//! locally, finally by slowing the whole law (a time scale c slows v, ω by c and a, α by c²).

use shared_types::geometry::wrap_angle;

/// The limits of the time law, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Speed (m/s).
    pub v_max: f64,
    /// Tangential acceleration (m/s²).
    pub a_max: f64,
    /// Yaw rate (rad/s).
    pub omega_max: f64,
    /// Yaw acceleration (rad/s²).
    pub alpha_max: f64,
    /// Speed of either wheel (m/s).
    pub wheel_max: f64,
    /// Distance between the driven wheels, B1 (m).
    pub track: f64,
    /// Clearance (m) at or below which the speed is `slow_factor · v_max` …
    pub slow_from: f64,
    /// … rising linearly to v_max at `slow_from + slow_span` (m).
    pub slow_span: f64,
    /// Fraction of v_max kept closest to obstacles, 0…1.
    pub slow_factor: f64,
}

/// The rates a follower sees on a timed polyline, by the discrete definitions below (shared by
/// the law's own check; the tests recompute them independently).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Peaks {
    /// max segment length / duration.
    pub v: f64,
    /// max |Δ segment speed| / (mean of the two durations), from rest and to rest included.
    pub a: f64,
    /// max |heading change at a vertex| / (mean of the two durations).
    pub omega: f64,
    /// max |Δω between vertices| / segment duration.
    pub alpha: f64,
    /// max over vertices of the faster adjacent segment speed + |ω|·B1/2.
    pub wheel: f64,
}

/// Reusable buffers.
#[derive(Debug, Default)]
pub struct TimingScratch {
    seg: Vec<f64>,
    heading: Vec<f64>,
    kappa: Vec<f64>,
    cap: Vec<f64>,
    speed: Vec<f64>,
    omega: Vec<f64>,
}

/// Fills `times` (same length as `points`, metres in any rotation of `map`) for a path that
/// starts and ends at rest. `clearance[i]` is point i's distance to the nearest obstacle (m).
/// Returns the final time scale (1 when the local caps sufficed, > 1 when the whole law had to
/// be slowed to meet a limit).
pub fn time_law(points: &[(f64, f64)], clearance: &[f64], limits: &Limits, s: &mut TimingScratch, times: &mut Vec<f64>) -> f64 {
    let n = points.len();
    times.clear();
    times.resize(n, 0.0);
    if n < 2 {
        return 1.0;
    }
    s.seg.clear();
    s.heading.clear();
    for w in points.windows(2) {
        let (dx, dy) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        s.seg.push(dx.hypot(dy));
        s.heading.push(dy.atan2(dx));
    }
    if s.seg.iter().sum::<f64>() <= 0.0 {
        return 1.0;
    }
    s.kappa.clear();
    s.kappa.resize(n, 0.0);
    for j in 1..n - 1 {
        let arc = 0.5 * (s.seg[j - 1] + s.seg[j]);
        if arc > 0.0 {
            s.kappa[j] = wrap_angle(s.heading[j] - s.heading[j - 1]) / arc;
        }
    }
    s.cap.clear();
    for j in 0..n {
        let k = s.kappa[j].abs();
        let near = ((clearance.get(j).copied().unwrap_or(f64::INFINITY) - limits.slow_from) / limits.slow_span.max(1e-9)).clamp(0.0, 1.0);
        let mut cap = limits.v_max * (limits.slow_factor + (1.0 - limits.slow_factor) * near);
        cap = cap.min(limits.wheel_max / (1.0 + k * limits.track * 0.5));
        if k > 0.0 {
            cap = cap.min(limits.omega_max / k);
        }
        let dk_prev = if j > 0 { (s.kappa[j] - s.kappa[j - 1]).abs() } else { 0.0 };
        let dk_next = if j + 1 < n { (s.kappa[j + 1] - s.kappa[j]).abs() } else { 0.0 };
        let dk = dk_prev.max(dk_next);
        if dk > 0.0 {
            let ds = s.seg[j.min(n - 2)].max(s.seg[j.saturating_sub(1)]);
            cap = cap.min((limits.alpha_max * ds / dk).sqrt());
        }
        s.cap.push(cap);
    }
    s.cap[0] = 0.0;
    s.cap[n - 1] = 0.0;
    const LOCAL_ROUNDS: usize = 30;
    for _ in 0..LOCAL_ROUNDS {
        passes(s, limits.a_max);
        integrate(s, limits.a_max, times);
        if !reduce_local(points, times, limits, s) {
            break;
        }
    }
    passes(s, limits.a_max);
    integrate(s, limits.a_max, times);
    let p = peaks(points, times, limits.track, &mut s.omega);
    let ratio = (p.v / limits.v_max)
        .max((p.a / limits.a_max).sqrt())
        .max(p.omega / limits.omega_max)
        .max((p.alpha / limits.alpha_max).sqrt())
        .max(p.wheel / limits.wheel_max);
    if ratio <= 1.0 {
        return 1.0;
    }
    let scale = ratio * (1.0 + 1e-9);
    for t in times.iter_mut() {
        *t *= scale;
    }
    scale
}

/// Forward and backward acceleration passes over the caps into `speed`.
fn passes(s: &mut TimingScratch, a_max: f64) {
    let n = s.cap.len();
    s.speed.clear();
    s.speed.extend_from_slice(&s.cap);
    for i in 0..n - 1 {
        let reach = (s.speed[i] * s.speed[i] + 2.0 * a_max * s.seg[i]).sqrt();
        s.speed[i + 1] = s.speed[i + 1].min(reach);
    }
    for i in (0..n - 1).rev() {
        let reach = (s.speed[i + 1] * s.speed[i + 1] + 2.0 * a_max * s.seg[i]).sqrt();
        s.speed[i] = s.speed[i].min(reach);
    }
}

/// Constant acceleration between points: Δt = 2·Δs / (v_i + v_{i+1}).
fn integrate(s: &TimingScratch, a_max: f64, times: &mut [f64]) {
    let n = s.speed.len();
    times[0] = 0.0;
    for i in 0..n - 1 {
        let sum = s.speed[i] + s.speed[i + 1];
        let dt = if s.seg[i] == 0.0 {
            0.0
        } else if sum > 0.0 {
            2.0 * s.seg[i] / sum
        } else {
            // Both ends at rest (a two-point path): accelerate half-way, brake the other half.
            2.0 * (s.seg[i] / a_max).sqrt()
        };
        times[i + 1] = times[i] + dt;
    }
}

// Vertex j needs segments j − 1 and j and ω at j ± 1: indices are clearer than zipped iterators.
#[allow(clippy::needless_range_loop)]
/// Lowers the caps around every vertex whose discrete ω, α or wheel speed is too high.
/// Returns whether anything was lowered.
fn reduce_local(points: &[(f64, f64)], times: &[f64], limits: &Limits, s: &mut TimingScratch) -> bool {
    let n = points.len();
    let mut omega = std::mem::take(&mut s.omega);
    vertex_rates(points, times, &mut omega);
    let mut lowered = false;
    let dt = |i: usize| times[i + 1] - times[i];
    let mut lower = |cap: &mut Vec<f64>, j: usize, factor: f64| {
        for c in &mut cap[j.saturating_sub(1)..=(j + 1).min(n - 1)] {
            *c *= factor;
        }
        lowered = true;
    };
    for j in 1..n - 1 {
        let v = (s.seg[j - 1] / dt(j - 1)).max(s.seg[j] / dt(j));
        let r_omega = omega[j].abs() / limits.omega_max;
        let r_wheel = (v + omega[j].abs() * limits.track * 0.5) / limits.wheel_max;
        let r = r_omega.max(r_wheel);
        if r > 1.0 {
            lower(&mut s.cap, j, 0.98 / r);
        }
    }
    for j in 0..n - 1 {
        let d = dt(j);
        if d > 0.0 {
            let r = ((omega[j + 1] - omega[j]).abs() / d / limits.alpha_max).sqrt();
            if r > 1.0 {
                lower(&mut s.cap, j, 0.98 / r);
                lower(&mut s.cap, j + 1, 0.98 / r);
            }
        }
    }
    s.omega = omega;
    lowered
}

/// ω at each vertex (0 at both ends: the follower turns on the spot there, thesis §8).
fn vertex_rates(points: &[(f64, f64)], times: &[f64], omega: &mut Vec<f64>) {
    let n = points.len();
    omega.clear();
    omega.resize(n, 0.0);
    for j in 1..n - 1 {
        let h0 = (points[j].1 - points[j - 1].1).atan2(points[j].0 - points[j - 1].0);
        let h1 = (points[j + 1].1 - points[j].1).atan2(points[j + 1].0 - points[j].0);
        let span = 0.5 * (times[j + 1] - times[j - 1]);
        if span > 0.0 {
            omega[j] = wrap_angle(h1 - h0) / span;
        }
    }
}

#[allow(clippy::needless_range_loop)] // as in `reduce_local`
/// The peak rates of a timed polyline (see [`Peaks`]); `omega` is scratch.
pub fn peaks(points: &[(f64, f64)], times: &[f64], track: f64, omega: &mut Vec<f64>) -> Peaks {
    let n = points.len();
    let mut p = Peaks::default();
    if n < 2 {
        return p;
    }
    vertex_rates(points, times, omega);
    let dt = |i: usize| times[i + 1] - times[i];
    let speed = |i: usize| {
        let d = dt(i);
        let len = (points[i + 1].0 - points[i].0).hypot(points[i + 1].1 - points[i].1);
        if d > 0.0 { len / d } else { 0.0 }
    };
    for i in 0..n - 1 {
        p.v = p.v.max(speed(i));
        if dt(i) > 0.0 {
            p.alpha = p.alpha.max((omega[i + 1] - omega[i]).abs() / dt(i));
        }
    }
    // Acceleration at every vertex, with rest before the first and after the last segment.
    for j in 0..n {
        let (v0, d0) = if j == 0 { (0.0, 0.0) } else { (speed(j - 1), dt(j - 1)) };
        let (v1, d1) = if j == n - 1 { (0.0, 0.0) } else { (speed(j), dt(j)) };
        let span = 0.5 * (d0 + d1);
        if span > 0.0 {
            p.a = p.a.max((v1 - v0).abs() / span);
        }
        p.omega = p.omega.max(omega[j].abs());
        p.wheel = p.wheel.max(v0.max(v1) + omega[j].abs() * track * 0.5);
    }
    p
}
