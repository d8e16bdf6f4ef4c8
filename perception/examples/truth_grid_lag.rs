//! Diagnostic (issue 12): the lag between a simulated recording's ranges and the simulator's
//! truth, measured beam by beam instead of through a grid. Each measured range is compared with
//! the range the simulator's own ray caster (`sim::World::cast`) gives from the true laser pose
//! at the beam's time (scan stamp + its place in the sweep, 0.1 s / 1024 steps, scip2.md §4).
//! The residual is fitted by least squares as `c + δ·ṙ + d·g`, with ṙ the range's rate of
//! change along the true motion and g its change per metre of laser moved forward: δ is a time
//! lag (s, positive = the range belongs to a later time than its stamp says), d a mount offset
//! (m, positive = the laser sits further forward than the config says), per motion kind.
//!
//! `cargo run -p perception --example truth_grid_lag -- DRIVE.mcap SCENARIO.toml`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::path::Path;

use shared_types::config::RobotConfig;
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

#[path = "shared/sim_truth.rs"]
mod sim_truth;
use sim_truth::at;

/// Normal equations of `resid = c + δ·ṙ + d·g` for one motion kind.
#[derive(Default)]
struct Fit {
    ata: [[f64; 3]; 3],
    atb: [f64; 3],
    n: usize,
    sum_r: f64,
}

impl Fit {
    fn add(&mut self, resid: f64, rate: f64, grad: f64) {
        let a = [1.0, rate, grad];
        for i in 0..3 {
            for j in 0..3 {
                self.ata[i][j] += a[i] * a[j];
            }
            self.atb[i] += a[i] * resid;
        }
        self.n += 1;
        self.sum_r += resid;
    }

    /// (c, δ, d) by Cramer's rule; zeros when singular.
    fn solve(&self) -> [f64; 3] {
        let m = self.ata;
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det(&m);
        if d.abs() < 1e-12 {
            return [0.0; 3];
        }
        let mut out = [0.0; 3];
        for (k, slot) in out.iter_mut().enumerate() {
            let mut mk = m;
            for (row, b) in mk.iter_mut().zip(self.atb) {
                row[k] = b;
            }
            *slot = det(&mk) / d;
        }
        out
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (mcap, scenario) = (Path::new(&args[1]), Path::new(&args[2]));
    let rec = perception::replay::load(mcap).unwrap();
    let truth = sim_truth::read(mcap);
    assert!(truth.len() > 2, "no sim/truth in {}", mcap.display());
    let scenario = sim::scenario::Scenario::load(scenario).unwrap();
    let world = &scenario.world;
    let robot: RobotConfig = rec.attached_config("configs/robot.toml", &mcap.with_file_name("robot.toml")).unwrap().expect("robot.toml attached");
    let mount = robot.laser.base_from_laser();
    eprintln!("mount in the recording {mount:?}, in the scenario {:?}", scenario.robot.laser.base_from_laser());
    let t0 = truth[0].0;
    let range = |base: &Pose2, angle: f64, forward: f64| {
        let laser = base.compose(&Pose2::new(forward, 0.0, 0.0)).compose(&mount);
        world.cast(laser.x, laser.y, laser.theta + angle, 0.0, 5.6)
    };
    let (mut still, mut straight, mut turn) = (Fit::default(), Fit::default(), Fit::default());
    let h = 0.002;
    for s in rec.scans.iter().filter(|s| s.scan_stamp > t0 + 1_000_000_000) {
        let s = s.clone().raw_ranges();
        let base = at(&truth, s.scan_stamp);
        let ahead = at(&truth, s.scan_stamp + 100_000_000);
        let (v, w) = (ahead.distance_to(&base) / 0.1, wrap_angle(ahead.theta - base.theta).abs() / 0.1);
        let fit = if w > 0.1 { &mut turn } else if v > 0.03 { &mut straight } else { &mut still };
        for (k, &mm) in s.ranges_mm.iter().enumerate() {
            if mm < 20 {
                continue;
            }
            let angle = s.angle_min + k as f64 * s.angle_increment;
            let t = s.scan_stamp + (k as f64 * 0.1 / 1024.0 * 1e9) as u64;
            let (p, before, after) = (at(&truth, t), at(&truth, t - (h * 1e9) as u64), at(&truth, t + (h * 1e9) as u64));
            let (Some(r), Some(rb), Some(ra), Some(rf), Some(rr)) =
                (range(&p, angle, 0.0), range(&before, angle, 0.0), range(&after, angle, 0.0), range(&p, angle, 0.001), range(&p, angle, -0.001))
            else {
                continue;
            };
            let (rate, grad) = ((ra - rb) / (2.0 * h), (rf - rr) / 0.002);
            // Near an edge the range jumps: no derivative there.
            if rate.abs() > 2.0 || grad.abs() > 3.0 || (ra - r).abs() > 0.01 || (r - rb).abs() > 0.01 {
                continue;
            }
            let resid = f64::from(mm) * 1e-3 - r;
            if resid.abs() > 0.06 {
                continue;
            }
            fit.add(resid, rate, grad);
        }
    }
    for (name, fit) in [("still", &still), ("straight", &straight), ("turn", &turn)] {
        let [c, lag, dx] = fit.solve();
        println!("{name:>8}: {:>7} beams, mean residual {:+.2} mm; fit: offset {:+.2} mm, lag {:+.1} ms, mount forward {:+.2} mm", fit.n, fit.sum_r / fit.n.max(1) as f64 * 1e3, c * 1e3, lag * 1e3, dx * 1e3);
    }
}
