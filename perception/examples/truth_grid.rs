//! Diagnostic (issue 12): the grid of a simulated recording drawn from the simulator's true
//! poses (`sim/truth`), each beam from the true pose at its own time (scan stamp + its place in
//! the sweep + SHIFT), compared with the true map. Separates pose error from grid error, and
//! tests what the scan stamp means: with the right meaning SHIFT = 0 is best.
//!
//! `cargo run -p perception --example truth_grid -- DRIVE.mcap TRUE.yaml RESOLUTION SHIFT_S [per-beam|stamp] [all|still|straight|turn]`
//! (env `MOUNT_DX`: move the laser mount along x, m; `START`: draw the grid in that pose's frame; `TRUTH_TXT`: also write the truth as `t x y θ` lines;
//! `LAT`: print per scan `LAT stamp kind decode−stamp_ms speed_m/s` on stderr, to see whether the
//! stamp's latency differs between straight driving, turns and standstill).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::path::Path;

use perception::slam::{compare, occupancy, ScanInput};
use shared_types::config::RobotConfig;
use shared_types::Pose2;

#[path = "shared/sim_truth.rs"]
mod sim_truth;
use sim_truth::at;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (mcap, true_map, resolution, shift_s) = (Path::new(&args[1]), Path::new(&args[2]), args[3].parse::<f64>().unwrap(), args[4].parse::<f64>().unwrap());
    let per_beam = args.get(5).is_none_or(|m| m == "per-beam");
    let select = args.get(6).cloned().unwrap_or_else(|| "all".into());
    let rec = perception::replay::load(mcap).unwrap();
    let truth = sim_truth::read(mcap);
    if let Ok(out) = std::env::var("TRUTH_TXT") {
        let text: String = truth.iter().map(|(t, p)| format!("{:.9} {} {} {}\n", *t as f64 * 1e-9, p.x, p.y, p.theta)).collect();
        std::fs::write(out, text).unwrap();
    }
    assert!(truth.len() > 2, "no sim/truth in {}", mcap.display());
    let robot: RobotConfig = rec.attached_config("configs/robot.toml", &mcap.with_file_name("robot.toml")).unwrap().expect("robot.toml attached");
    let dx: f64 = std::env::var("MOUNT_DX").ok().and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let mount = Pose2::new(dx, 0.0, 0.0).compose(&robot.laser.base_from_laser());
    eprintln!("mount {mount:?}");
    let shift = (shift_s * 1e9) as i64;
    let (mut scans, mut poses) = (Vec::new(), Vec::new());
    for s in rec.scans.iter().filter(|s| s.scan_stamp > truth[0].0 + 1_000_000_000) {
        let stamp = (s.scan_stamp as i64 + shift) as u64;
        let base = at(&truth, stamp);
        let ahead = at(&truth, stamp + 100_000_000);
        let (dd, dth) = (ahead.distance_to(&base) / 0.1, shared_types::geometry::wrap_angle(ahead.theta - base.theta).abs() / 0.1);
        let kind = if dth > 0.1 { "turn" } else if dd > 0.03 { "straight" } else { "still" };
        if std::env::var("LAT").is_ok() {
            eprintln!("LAT {} {kind} {:.2} {:.2}", s.scan_stamp, (s.decoded_stamp as f64 - s.scan_stamp as f64) * 1e-6, dd);
        }
        if !(select == "all" || select == kind) {
            continue;
        }
        let mut points = Vec::new();
        for (k, &mm) in s.ranges_mm.iter().enumerate() {
            if mm < 20 {
                continue;
            }
            let (r, a) = (f64::from(mm) * 1e-3, s.angle_min + k as f64 * s.angle_increment);
            let beam_base = if per_beam { at(&truth, stamp + (k as f64 * 0.1 / 1024.0 * 1e9) as u64) } else { base };
            let (x, y) = base.inverse().compose(&beam_base).compose(&mount).transform_point(r * a.cos(), r * a.sin());
            points.push([x, y]);
        }
        scans.push(ScanInput { stamp: stamp as f64 * 1e-9, odom: base, points, beam_times: Vec::new(), base_from_laser: mount });
        poses.push(base);
    }
    // `START=x,y,θ`: draw the grid in the frame of that pose and compare it aligned by that pose
    // (`robot map compare --start`), i.e. as a map whose frame is its first pose, cells turned
    // against the true map's. Maps from `robot map record` are not like that: their frame is the
    // operator's initial pose's frame (in the simulator the true one), so their cells are
    // parallel to the true map's and START should stay unset for them.
    let start = std::env::var("START").ok().map_or(Pose2::default(), |v| {
        let v: Vec<f64> = v.split(',').map(|t| t.parse().unwrap()).collect();
        Pose2::new(v[0], v[1], v[2])
    });
    let poses: Vec<Pose2> = poses.iter().map(|p| start.inverse().compose(p)).collect();
    let grid = occupancy::grid(&scans, &poses, resolution, 5.6).unwrap();
    let (_, true_grid) = shared_types::map::load_map(true_map).unwrap();
    let c = compare::compare(&grid, &true_grid, start, 2.0);
    println!("shift {shift_s:+.3} s, {}: {} scans, {}", if per_beam { "per-beam" } else { "stamp" }, scans.len(), serde_json::to_string(&c).unwrap());
}
