//! Diagnostic (issue 12): a recorded drive's inputs to the map builder against the simulator's
//! truth: the scan stamps' spacing, and the odometry (rt-loop's model pose at each scan's stamp)
//! moved between consecutive scans against the true motion between the same stamps. A drive
//! recorded on a loaded machine can be told from a quiet one by these before any SLAM runs.
//!
//! `cargo run --release -p perception --example odom_vs_truth -- DRIVE.mcap`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::path::Path;

use shared_types::geometry::wrap_angle;
use shared_types::Pose2;

#[path = "shared/sim_truth.rs"]
mod sim_truth;

fn percentiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!("p50 {:.2}, p90 {:.2}, p99 {:.2}, max {:.2}", q(0.5), q(0.9), q(0.99), q(1.0))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mcap = Path::new(&args[1]);
    let truth = sim_truth::read(mcap);
    let (scans, _) = perception::slam::mcap_input::scans_from_recording(mcap, Pose2::default()).unwrap();
    let (mut gaps, mut trans_mm, mut rot_deg) = (Vec::new(), Vec::new(), Vec::new());
    for w in scans.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        gaps.push((b.stamp - a.stamp) * 1e3);
        let odom = a.odom.inverse().compose(&b.odom);
        let (ta, tb) = (sim_truth::at(&truth, (a.stamp * 1e9) as u64), sim_truth::at(&truth, (b.stamp * 1e9) as u64));
        let real = ta.inverse().compose(&tb);
        trans_mm.push(1e3 * (odom.x - real.x).hypot(odom.y - real.y));
        rot_deg.push(wrap_angle(odom.theta - real.theta).to_degrees().abs());
    }
    println!("{} scans", scans.len());
    println!("stamp spacing (ms): {}", percentiles(gaps));
    println!("odometry increment error (mm): {}", percentiles(trans_mm));
    println!("odometry increment error (deg): {}", percentiles(rot_deg));
}
