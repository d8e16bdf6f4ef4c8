//! Diagnostic (issue 12): the map builder on a simulated drive, its poses against the
//! simulator's true poses (`sim/truth` in the same recording) and its grid against the true map,
//! with the builder's settings overridable from the environment, so a change to the SLAM can be
//! judged by pose error and map figures in seconds instead of a whole e2e run. Where
//! `truth_grid` separates grid error from pose error (grid from the true poses), this shows
//! where the built poses go wrong.
//!
//! `cargo run -p perception --example slam_vs_truth -- DRIVE.mcap TRUE.yaml START_X,START_Y,START_θ [TRAJECTORY_OUT]`
//!
//! Environment (all optional, defaults = `SlamConfig::for_resolution(RES)`): `RES` (output grid,
//! m, default 0.02), `SUBMAP_RES`, `HIT_SIGMA`, `SUBMAP_SCANS`, `LOOP_MIN_SCORE`,
//! `VOXEL`, `PRIOR_T`, `PRIOR_R`, `LOOP_SIGMA_T`, `LOOP_SIGMA_R`, `LASER_X` (mount x for logs without robot.toml), `EVERY`
//! (print the pose error of every N-th scan, default 25); `NO_DESKEW` (scans as measured), `FINE_ANCHOR=off|translation|full`,
//! `ODOM_TRUTH` (the true poses as odometry: does the front end keep a perfect prediction?).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::path::Path;

use perception::slam::{compare, SlamConfig};
use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

#[path = "shared/sim_truth.rs"]
mod sim_truth;
use sim_truth::at;

fn env(key: &str, default: f64) -> f64 {
    std::env::var(key).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// One point per `voxel` cell, within `range`.
fn voxel_filter(points: &[[f64; 2]], voxel: f64, range: f64) -> Vec<[f64; 2]> {
    let mut seen = std::collections::HashSet::new();
    points.iter().filter(|p| p[0].hypot(p[1]) <= range && seen.insert(((p[0] / voxel).floor() as i64, (p[1] / voxel).floor() as i64))).copied().collect()
}

/// `FIELD_TRUTH`: is the true pose the matcher's optimum? Every 10th scan is refined from its
/// true pose against a submap field made of the 50 scans before it at their true poses (each
/// de-skewed by the true motion); prints how far the refinement moves it.
fn field_truth(scans: &[perception::slam::ScanInput], truth: &[(u64, Pose2)], c: &SlamConfig) {
    use perception::slam::{deskew, field::Field, scan_match};
    let pose = |i: usize| at(truth, (scans[i].stamp * 1e9) as u64);
    let points = |i: usize, voxel: f64| {
        let j = (i + 1).min(scans.len() - 1);
        let v = deskew::twist(&pose(i), scans[i].stamp, &pose(j), scans[j].stamp);
        let mut out = Vec::new();
        deskew::deskew(&scans[i], &v, &mut out);
        voxel_filter(&out, voxel, c.match_range)
    };
    let (mut n, mut sum_m, mut sum_deg) = (0.0, 0.0, 0.0);
    for i in (60..scans.len()).step_by(10) {
        let mut field = Field::new(c.submap_resolution, c.hit_sigma);
        for j in i - 50..i {
            let p = pose(j);
            let hits: Vec<[f64; 2]> = points(j, c.submap_resolution).iter().map(|q| { let (x, y) = p.transform_point(q[0], q[1]); [x, y] }).collect();
            field.insert(&hits);
        }
        let t = pose(i);
        let r = scan_match::refine(&field, &points(i, c.voxel), t, c.prior_weights, 20);
        let (d, dth) = (r.pose.distance_to(&t), wrap_angle(r.pose.theta - t.theta).to_degrees());
        println!("scan {i:4}: refined from the truth moves {:5.1} mm (dx {:+5.1}, dy {:+5.1}), {dth:+.2}°, score {:.3}", 1e3 * d, 1e3 * (r.pose.x - t.x), 1e3 * (r.pose.y - t.y), r.score);
        n += 1.0;
        sum_m += d;
        sum_deg += dth.abs();
    }
    println!("mean move from the truth {:.1} mm, {:.2}°", 1e3 * sum_m / n, sum_deg / n);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (mcap, true_map) = (Path::new(&args[1]), Path::new(&args[2]));
    let s: Vec<f64> = args[3].split(',').map(|v| v.parse().unwrap()).collect();
    let start = Pose2::new(s[0], s[1], s[2]);
    let mut c = SlamConfig::for_resolution(env("RES", 0.02));
    c.submap_resolution = env("SUBMAP_RES", c.submap_resolution);
    c.hit_sigma = env("HIT_SIGMA", c.hit_sigma);
    c.voxel = env("VOXEL", c.voxel);
    c.prior_weights = (env("PRIOR_T", c.prior_weights.0), env("PRIOR_R", c.prior_weights.1));
    c.submap_scans = env("SUBMAP_SCANS", c.submap_scans as f64) as usize;
    c.loop_min_score = env("LOOP_MIN_SCORE", c.loop_min_score);
    c.loop_sigma = (env("LOOP_SIGMA_T", c.loop_sigma.0), env("LOOP_SIGMA_R", c.loop_sigma.1));
    c.fine.rounds = env("FINE_ROUNDS", c.fine.rounds as f64) as usize;
    c.fine.candidates = env("FINE_CANDIDATES", c.fine.candidates as f64) as usize;
    c.fine.radius = env("FINE_RADIUS", c.fine.radius);
    c.fine.target_half_width = env("FINE_HALF_WIDTH", c.fine.target_half_width as f64) as usize;
    c.fine.voxel = env("FINE_VOXEL", c.fine.voxel);
    c.fine.source_half_width = env("FINE_SOURCE_HALF_WIDTH", c.fine.source_half_width as f64) as usize;
    c.fine.min_sigma = (env("FINE_SIGMA_T", c.fine.min_sigma.0), env("FINE_SIGMA_R", c.fine.min_sigma.1));
    if let Ok(v) = std::env::var("FINE_ANCHOR") {
        c.fine.anchor = match v.as_str() { "off" => perception::slam::fine::Anchor::Off, "translation" => perception::slam::fine::Anchor::Translation, _ => perception::slam::fine::Anchor::Full };
    }
    let truth = sim_truth::read(mcap);
    let (mut scans, _) = perception::slam::mcap_input::scans_from_recording(mcap, Pose2::new(env("LASER_X", 0.0), 0.0, 0.0)).unwrap();
    for scan in &mut scans {
        if std::env::var("NO_DESKEW").is_ok() {
            scan.beam_times.clear();
        }
        if std::env::var("ODOM_TRUTH").is_ok() && truth.len() > 1 {
            scan.odom = at(&truth, (scan.stamp * 1e9) as u64);
        }
    }
    if std::env::var("FIELD_TRUTH").is_ok() {
        field_truth(&scans, &truth, &c);
        return;
    }
    let result = perception::slam::build(&scans, &c, "drive", &mut |_: usize, _: usize| {}).unwrap();
    let grid = perception::slam::occupancy::grid(&perception::slam::deskew::with_poses(&scans, &result.poses), &result.poses, c.resolution, c.match_range).unwrap();
    let stamps: Vec<f64> = scans.iter().map(|s| s.stamp).collect();
    let poses = &result.poses;
    let true_from_built = start.compose(&poses[0].inverse());
    let (_, truth_grid) = shared_types::map::load_map(true_map).unwrap();
    let figures = compare::compare(&grid, &truth_grid, true_from_built, 2.0);
    if let Some(out) = args.get(4) {
        let text: String = stamps.iter().zip(poses).map(|(t, p)| format!("{t:.6} {} {} {}\n", p.x, p.y, p.theta)).collect();
        std::fs::write(out, text).unwrap();
    }
    let mut scores: Vec<f64> = result.loop_closures.iter().map(|l| l.score).collect();
    scores.sort_by(f64::total_cmp);
    println!("{} scans, {} loop closures (scores {:.3?}), {}", poses.len(), scores.len(), scores, serde_json::to_string(&figures).unwrap());
    println!("fine refinement: {}", serde_json::to_string(&result.fine).unwrap());
    if truth.len() < 2 {
        println!("no sim/truth in {}: no pose error", mcap.display());
        return;
    }
    let every = env("EVERY", 25.0).max(1.0) as usize;
    let (mut sum_m, mut sum_deg) = (0.0, 0.0);
    for (k, (t, p)) in stamps.iter().zip(poses).enumerate() {
        let built = true_from_built.compose(p);
        let truth = at(&truth, (t * 1e9) as u64);
        let (dx, dy, dth) = (built.x - truth.x, built.y - truth.y, wrap_angle(built.theta - truth.theta).to_degrees());
        sum_m += dx.hypot(dy);
        sum_deg += dth.abs();
        if k % every == 0 {
            println!("scan {k:4}: {:5.1} mm (dx {:+5.1}, dy {:+5.1}), {dth:+.2}°", 1e3 * dx.hypot(dy), 1e3 * dx, 1e3 * dy);
        }
    }
    let n = poses.len() as f64;
    println!("mean pose error {:.1} mm, {:.2}°", 1e3 * sum_m / n, sum_deg / n);
    let pairs: Vec<(Pose2, Pose2)> = stamps.iter().zip(poses).map(|(t, p)| (true_from_built.compose(p), at(&truth, (t * 1e9) as u64))).collect();
    error_structure(&pairs, &grid, &truth_grid, true_from_built);
    if std::env::var("FINE_EDGES").is_ok() {
        fine_edges(&scans, &result.poses, &pairs, &c);
    }
    if std::env::var("NOISE_SWEEP").is_ok() {
        noise_sweep(&scans, &pairs, &truth_grid, true_from_built, &c);
    }
}

/// `FINE_EDGES`: the refinement stage's matches from the built poses, each against the true
/// relative pose of its two nodes, beside the built poses' own relative error: are the new
/// edges more accurate than the graph they correct?
fn fine_edges(scans: &[perception::slam::ScanInput], poses: &[Pose2], pairs: &[(Pose2, Pose2)], c: &SlamConfig) {
    use perception::slam::fine;
    // `FINE_EDGES=truth`: matched from the true poses (the matcher's own error, no graph's).
    let truths: Vec<Pose2> = pairs.iter().map(|p| p.1).collect();
    let poses = if std::env::var("FINE_EDGES").is_ok_and(|v| v == "truth") { &truths[..] } else { poses };
    let node_scans: Vec<usize> = (0..poses.len()).filter(|i| i % c.node_every == 0 || i + 1 == poses.len()).collect();
    let nodes: Vec<Pose2> = node_scans.iter().map(|&i| poses[i]).collect();
    let deskewed = perception::slam::deskew::with_poses(scans, poses);
    let input = fine::Input { scans: &deskewed, node_scans: &node_scans, range: c.match_range, gap: 3 * c.submap_scans, huber: c.loop_huber };
    let mut stats = fine::FineStats::default();
    let edges = fine::matches(&input, poses, &nodes, &c.fine, &mut stats);
    let (mut e_fine, mut e_graph, mut n) = (0.0, 0.0, 0.0);
    let mut worst = Vec::new();
    for e in &edges {
        let (sm, sk) = (node_scans[e.from], node_scans[e.to]);
        let truth = pairs[sm].1.inverse().compose(&pairs[sk].1);
        let graph = poses[sm].inverse().compose(&poses[sk]);
        let (df, dg) = (e.measurement.distance_to(&truth), graph.distance_to(&truth));
        e_fine += df * df;
        e_graph += dg * dg;
        n += 1.0;
        worst.push((df, sm, sk, 1e3 * (e.measurement.x - truth.x), 1e3 * (e.measurement.y - truth.y), 1.0 / e.information[0].sqrt()));
    }
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("fine edges {}: relative error RMS {:.2} mm; the built poses' on the same pairs {:.2} mm; {}", edges.len(), 1e3 * (e_fine / n).sqrt(), 1e3 * (e_graph / n).sqrt(), serde_json::to_string(&stats).unwrap());
    for w in worst.iter().take(8) {
        println!("  worst: {:.1} mm scans {} → {} (dx {:+.1} dy {:+.1} mm, σ {:.1} mm)", 1e3 * w.0, w.1, w.2, w.3, w.4, 1e3 * w.5);
    }
}

/// `NOISE_SWEEP`: the figure of grids drawn by the builder's own grid code from the TRUE poses
/// plus Gaussian noise of growing σ (position per axis, heading), several seeds each: how
/// precise the poses must be for the 2 % figure.
fn noise_sweep(scans: &[perception::slam::ScanInput], pairs: &[(Pose2, Pose2)], truth_grid: &shared_types::map::OccupancyGrid, true_from_built: Pose2, c: &SlamConfig) {
    let built_from_true = true_from_built.inverse();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut gauss = || {
        // Box–Muller on a xorshift: deterministic, no dependency.
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    // The built positions with the true headings and the other way round: which part matters.
    let mean_dth = pairs.iter().map(|(b, t)| wrap_angle(b.theta - t.theta)).sum::<f64>() / pairs.len() as f64;
    println!("mean signed heading error {:+.3}°", mean_dth.to_degrees());
    type Mix<'a> = (&'a str, &'a dyn Fn(&Pose2, &Pose2) -> Pose2);
    let mixes: [Mix<'_>; 4] = [
        ("built positions, true headings", &|b, t| Pose2::new(b.x, b.y, t.theta)),
        ("true positions, built headings", &|b, t| Pose2::new(t.x, t.y, b.theta)),
        ("true poses, headings + mean error", &|_, t| Pose2::new(t.x, t.y, t.theta + mean_dth)),
        ("built poses, headings - mean error", &|b, _| Pose2::new(b.x, b.y, b.theta - mean_dth)),
    ];
    for (name, mix) in mixes {
        let poses: Vec<Pose2> = pairs.iter().map(|(b, t)| built_from_true.compose(&mix(b, t))).collect();
        let grid = perception::slam::occupancy::grid(&perception::slam::deskew::with_poses(scans, &poses), &poses, c.resolution, c.match_range).unwrap();
        println!("{name}: occupied in free {:.2} %", 100.0 * compare::compare(&grid, truth_grid, true_from_built, 2.0).occupied_in_free);
    }
    for (sd_m, sd_deg) in [(0.0, 0.0), (0.001, 0.0), (0.002, 0.0), (0.004, 0.0), (0.0, 0.05), (0.0, 0.1), (0.002, 0.05), (0.004, 0.1)] {
        let mut figures = Vec::new();
        for _ in 0..if sd_m + sd_deg > 0.0 { 3 } else { 1 } {
            let poses: Vec<Pose2> = pairs
                .iter()
                .map(|(_, t)| {
                    let p = Pose2::new(t.x + sd_m * gauss(), t.y + sd_m * gauss(), t.theta + sd_deg.to_radians() * gauss());
                    built_from_true.compose(&p)
                })
                .collect();
            let grid = perception::slam::occupancy::grid(&perception::slam::deskew::with_poses(scans, &poses), &poses, c.resolution, c.match_range).unwrap();
            figures.push(100.0 * compare::compare(&grid, truth_grid, true_from_built, 2.0).occupied_in_free);
        }
        println!("true poses + noise σ {:.1} mm, {:.2}°: occupied in free {:.2?} %", 1e3 * sd_m, sd_deg, figures);
    }
}

/// RMS and max of the position error, then the rigid transform that best maps the built poses
/// onto the true ones (least squares on positions, mean heading difference): how much of the
/// error is one global offset / rotation of the whole map, how much is local, and the figure
/// the map would score with the global part removed.
fn error_structure(pairs: &[(Pose2, Pose2)], grid: &shared_types::map::OccupancyGrid, truth_grid: &shared_types::map::OccupancyGrid, true_from_built: Pose2) {
    let n = pairs.len() as f64;
    let stats = |f: &dyn Fn(&Pose2) -> Pose2| {
        let d: Vec<f64> = pairs.iter().map(|(b, t)| f(b).distance_to(t)).collect();
        let r: Vec<f64> = pairs.iter().map(|(b, t)| wrap_angle(f(b).theta - t.theta).abs().to_degrees()).collect();
        ((d.iter().map(|v| v * v).sum::<f64>() / n).sqrt(), d.iter().copied().fold(0.0, f64::max), r.iter().copied().fold(0.0, f64::max))
    };
    let (rms, max, max_deg) = stats(&|p| *p);
    println!("position error RMS {:.1} mm, max {:.1} mm, heading max {max_deg:.2}°", 1e3 * rms, 1e3 * max);
    // Least-squares rotation + translation taking built positions onto true ones (2-D Procrustes).
    let (mb, mt) = pairs.iter().fold(([0.0; 2], [0.0; 2]), |(a, b), (p, t)| ([a[0] + p.x / n, a[1] + p.y / n], [b[0] + t.x / n, b[1] + t.y / n]));
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (p, t) in pairs {
        let (bx, by, tx, ty) = (p.x - mb[0], p.y - mb[1], t.x - mt[0], t.y - mt[1]);
        sxx += bx * tx + by * ty;
        sxy += bx * ty - by * tx;
    }
    let angle = sxy.atan2(sxx);
    let (s, c) = angle.sin_cos();
    let fix = Pose2::new(mt[0] - (c * mb[0] - s * mb[1]), mt[1] - (s * mb[0] + c * mb[1]), angle);
    let (rms2, max2, max_deg2) = stats(&|p| fix.compose(p));
    println!(
        "best rigid fit: dx {:+.1} mm, dy {:+.1} mm, dθ {:+.3}°; residual RMS {:.1} mm, max {:.1} mm, heading max {max_deg2:.2}°",
        1e3 * fix.x, 1e3 * fix.y, angle.to_degrees(), 1e3 * rms2, 1e3 * max2
    );
    let fixed = compare::compare(grid, truth_grid, fix.compose(&true_from_built), 2.0);
    println!("figure aligned by the best rigid fit: {}", serde_json::to_string(&fixed).unwrap());
    if std::env::var("ALIGN_SEARCH").is_ok() {
        // The best figure over small shifts of the built map's alignment (about the start): is
        // the map right but anchored a few mm off, or wrong in itself?
        let mut best = (f64::INFINITY, Pose2::default());
        for ix in -5..=5 {
            for iy in -5..=5 {
                for it in -4..=4 {
                    let d = Pose2::new(0.002 * f64::from(ix), 0.002 * f64::from(iy), (0.05 * f64::from(it)).to_radians());
                    let about_start = pairs[0].1.compose(&d).compose(&pairs[0].1.inverse());
                    let f = compare::compare(grid, truth_grid, about_start.compose(&true_from_built), 2.0).occupied_in_free;
                    if f < best.0 {
                        best = (f, d);
                    }
                }
            }
        }
        println!("best alignment shift (in the start's frame) dx {:+.0} mm, dy {:+.0} mm, dθ {:+.2}°: occupied in free {:.2} %", 1e3 * best.1.x, 1e3 * best.1.y, best.1.theta.to_degrees(), 100.0 * best.0);
    }
}
