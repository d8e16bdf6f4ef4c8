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
//! (print the pose error of every N-th scan, default 25); `NO_DESKEW` (scans as measured),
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
}
