//! Diagnostic (issues 13/17): how far the tracking ICP guess and the accepted match of each scan
//! of a simulated recording lie from the simulator's truth, split by motion (turning in place,
//! driving, standing), and what other guesses would have given.
//!
//! For each `robot/scan`: the recorded guess (rt-loop's model pose at the scan stamp, looked up in
//! the odometry history), the match (the pose fix), the truth at the scan stamp (first beam) and
//! at mid-sweep (+33 ms: 682 steps × 97.66 µs / 2, scip2.md), and the guess "last fix moved by the
//! model's motion since the last fix's stamp" ([`perception::odom_history::OdomHistory::guess`]).
//!
//! `cargo run -p perception --example turn_guess -- RUN.mcap [CONFIG_DIR] [--csv] [--export FROM_S TO_S OUT.txt.gz]`
//!
//! `--export` writes the scans from FROM_S to TO_S (seconds after the first scan) with the
//! odometry (every 5th sample), the truth at each stamp and the recorded guess and fix, as text
//! for `perception/tests/track_turning.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a diagnostic: a failure is a message

use std::path::Path;

use perception::odom_history::OdomHistory;
use shared_types::geometry::wrap_angle;
use shared_types::{Pose2, Stamp};

#[path = "shared/sim_truth.rs"]
mod sim_truth;
use sim_truth::at;

#[derive(serde::Deserialize)]
struct OdomRow {
    stamp: u64,
    x: f64,
    y: f64,
    theta: f64,
}

fn odometry(mcap: &Path) -> Vec<(u64, Pose2)> {
    let mut out = Vec::new();
    recording::McapFile::open(mcap)
        .unwrap()
        .for_each_message(|m| {
            if m.topic == "robot/odometry" {
                for r in m.records::<OdomRow>()? {
                    out.push((r.stamp, Pose2::new(r.x, r.y, r.theta)));
                }
            }
            Ok(())
        })
        .unwrap();
    out.sort_by_key(|e| e.0);
    out
}

/// (|Δθ| rad, |Δxy| m) of `a` against `b`.
fn err(a: &Pose2, b: &Pose2) -> (f64, f64) {
    (wrap_angle(a.theta - b.theta).abs(), (a.x - b.x).hypot(a.y - b.y))
}

#[derive(Default)]
struct Column(Vec<f64>);

impl Column {
    fn q(&self, p: f64) -> f64 {
        if self.0.is_empty() {
            return f64::NAN;
        }
        let mut v = self.0.clone();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p).round() as usize]
    }
}

#[derive(Default)]
struct Group {
    n: usize,
    fixed: usize,
    omega: Column,
    guess_th: Column,
    guess_xy: Column,
    delta_th: Column,
    delta_xy: Column,
    match_th: Column,
    match_xy: Column,
    match_mid_th: Column,
    replay_th: Column,
    replay_xy: Column,
    replay_fixed: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = Path::new(&args[1]);
    let csv = args.iter().any(|a| a == "--csv");
    let rec = perception::replay::load(path).unwrap();
    let truth = sim_truth::read(path);
    let odom = odometry(path);
    assert!(truth.len() > 2 && !odom.is_empty(), "needs sim/truth and robot/odometry");
    let fixes: std::collections::HashMap<u64, Pose2> = rec.fixes.iter().map(|f| (f.scan_stamp, f.pose_in_map)).collect();
    // This build's pipeline on the recorded scans and guesses (`perception replay`): the fixes
    // it gives where they differ from the recorded ones.
    let dir = Path::new(args.get(2).filter(|a| !a.starts_with("--")).map_or("configs/fast", |s| s.as_str()));
    let config: shared_types::config::PerceptionConfig = rec.attached_config("configs/perception.toml", &dir.join("perception.toml")).unwrap().unwrap();
    let robot: shared_types::config::RobotConfig = rec.attached_config("configs/robot.toml", &dir.join("robot.toml")).unwrap().unwrap();
    let grid = rec.attached_map().unwrap().unwrap();
    let report = perception::replay::replay(&rec, &grid, &config, &robot).unwrap();
    let mut replayed = fixes.clone();
    for m in &report.mismatches {
        match m.replayed {
            Some(p) => replayed.insert(m.scan_stamp, p),
            None => replayed.remove(&m.scan_stamp),
        };
    }
    for m in report.mismatches.iter().filter(|m| m.difference > 0.02) {
        let t = at(&truth, m.scan_stamp);
        eprintln!(
            "  differs at {:.1} s by {:.4}: recorded {:?} replayed {:?}",
            (m.scan_stamp - rec.scans[0].scan_stamp) as f64 * 1e-9,
            m.difference,
            m.recorded.map(|p| err(&p, &t)),
            m.replayed.map(|p| err(&p, &t))
        );
    }
    eprintln!("replay: {} recorded fixes, {} reproduced, {} differ (max {:.4})", report.fixes_recorded, report.fixes_reproduced, report.mismatches.len(), report.max_difference);
    let mut history = OdomHistory::new(10.0);
    let mut o = 0usize;
    let mut last_fix: Option<(Stamp, Pose2)> = None;
    let mut groups = [Group::default(), Group::default(), Group::default()];
    if csv {
        println!("t_s,omega_true,guess_dth,delta_dth,match_dth,match_mid_dth,guess_dxy,delta_dxy,match_dxy,fixed,replay_dth,replay_dxy");
    }
    let t0 = rec.scans.first().map_or(0, |s| s.scan_stamp);
    for s in &rec.scans {
        // What perception had heard when it picked the scan up.
        let picked = s.picked_stamp();
        while o < odom.len() && odom[o].0 <= picked {
            history.push(Stamp::from_nanos(odom[o].0), odom[o].1);
            o += 1;
        }
        let stamp = Stamp::from_nanos(s.scan_stamp);
        let t = at(&truth, s.scan_stamp);
        let mid = at(&truth, s.scan_stamp + 33_300_000);
        let ahead = at(&truth, s.scan_stamp + 50_000_000);
        let behind = at(&truth, s.scan_stamp.saturating_sub(50_000_000));
        let omega = wrap_angle(ahead.theta - behind.theta) / 0.1;
        let v = ahead.distance_to(&behind) / 0.1;
        let g = if omega.abs() > 0.05 && v < 0.02 { 0 } else if v >= 0.01 { 1 } else { 2 };
        let fix = fixes.get(&s.scan_stamp).copied();
        let lag: f64 = std::env::var("LAG_S").ok().and_then(|v| v.parse().ok()).unwrap_or(0.0);
        let back = |t: Stamp| Stamp::from_nanos(t.nanos_since(Stamp::ZERO).saturating_sub((lag * 1e9) as u64));
        let delta = last_fix.and_then(|(fs, fp)| history.guess(back(stamp), back(fs), fp, 0.25));
        let group = &mut groups[g];
        group.n += 1;
        group.omega.0.push(omega.abs());
        let ge = err(&s.guess_in_map, &t);
        group.guess_th.0.push(ge.0);
        group.guess_xy.0.push(ge.1);
        let de = delta.map(|d| err(&d, &t));
        if let Some(de) = de {
            group.delta_th.0.push(de.0);
            group.delta_xy.0.push(de.1);
        }
        let (me, mm) = match fix {
            Some(f) => {
                group.fixed += 1;
                let (me, mm) = (err(&f, &t), err(&f, &mid));
                group.match_th.0.push(me.0);
                group.match_xy.0.push(me.1);
                group.match_mid_th.0.push(mm.0);
                (me, mm)
            }
            None => ((f64::NAN, f64::NAN), (f64::NAN, f64::NAN)),
        };
        let mut re = (f64::NAN, f64::NAN);
        if let Some(r) = replayed.get(&s.scan_stamp) {
            re = err(r, &t);
            group.replay_fixed += 1;
            group.replay_th.0.push(re.0);
            group.replay_xy.0.push(re.1);
        }
        if csv {
            let d = de.unwrap_or((f64::NAN, f64::NAN));
            println!(
                "{:.3},{omega:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4}",
                (s.scan_stamp - t0) as f64 * 1e-9,
                ge.0,
                d.0,
                me.0,
                mm.0,
                ge.1,
                d.1,
                me.1,
                u8::from(fix.is_some()),
                re.0,
                re.1
            );
        }
        if let Some(f) = fix {
            last_fix = Some((stamp, f));
        }
    }
    if let Some(i) = args.iter().position(|a| a == "--export") {
        let (from, to) = (args[i + 1].parse::<f64>().unwrap(), args[i + 2].parse::<f64>().unwrap());
        export(&rec, &truth, &odom, t0, from, to, Path::new(&args[i + 3]));
    }
    for (name, g) in ["turning in place", "driving", "standing"].iter().zip(&groups) {
        eprintln!(
            "{name:17} scans {:4} fixed {:4} |ω| p50 {:.3} | guess Δθ p50 {:.4} p90 {:.4} Δxy p50 {:.4} | delta-guess Δθ p50 {:.4} p90 {:.4} Δxy p50 {:.4} | match Δθ p50 {:.4} p90 {:.4} Δxy p50 {:.4} | match vs mid-sweep Δθ p50 {:.4} | replayed: fixed {} Δθ p50 {:.4} p90 {:.4} Δxy p50 {:.4}",
            g.n,
            g.fixed,
            g.omega.q(0.5),
            g.guess_th.q(0.5),
            g.guess_th.q(0.9),
            g.guess_xy.q(0.5),
            g.delta_th.q(0.5),
            g.delta_th.q(0.9),
            g.delta_xy.q(0.5),
            g.match_th.q(0.5),
            g.match_th.q(0.9),
            g.match_xy.q(0.5),
            g.match_mid_th.q(0.5),
            g.replay_fixed,
            g.replay_th.q(0.5),
            g.replay_th.q(0.9),
            g.replay_xy.q(0.5),
        );
    }
}

/// The stretch `from`…`to` s of the recording as text lines (see `perception/tests/track_turning.rs`).
fn export(rec: &perception::replay::Recording, truth: &[(u64, Pose2)], odom: &[(u64, Pose2)], t0: u64, from: f64, to: f64, out: &Path) {
    use std::fmt::Write as _;
    use std::io::Write as _;
    let inside = |stamp: u64| (from..to).contains(&((stamp as f64 - t0 as f64) * 1e-9));
    let scans: Vec<_> = rec.scans.iter().filter(|s| inside(s.scan_stamp)).collect();
    let (first, last) = (scans[0].scan_stamp, scans[scans.len() - 1].picked_stamp());
    let mut text = String::from("# turning scans of soak seed 1 run 12 (main 7788430), see turn_guess.rs\n");
    let p = |p: &Pose2| format!("{:.6} {:.6} {:.6}", p.x, p.y, p.theta);
    // The fix before the first scan: where tracking starts from.
    let before = rec.fixes.iter().rfind(|f| f.scan_stamp < first).unwrap();
    writeln!(text, "start {} {}", before.scan_stamp, p(&before.pose_in_map)).unwrap();
    for (k, (stamp, pose)) in odom.iter().enumerate() {
        if *stamp + 2_000_000_000 >= first && *stamp <= last && k % 5 == 0 {
            writeln!(text, "odom {stamp} {}", p(pose)).unwrap();
        }
    }
    for s in scans {
        let fix = rec.fixes.iter().find(|f| f.scan_stamp == s.scan_stamp).map_or("none".to_string(), |f| p(&f.pose_in_map));
        writeln!(text, "scan {} {} {:.9} {:.9}", s.scan_stamp, s.picked_stamp(), s.angle_min, s.angle_increment).unwrap();
        writeln!(text, "truth {}", p(&at(truth, s.scan_stamp))).unwrap();
        writeln!(text, "recorded {} {fix}", p(&s.guess_in_map)).unwrap();
        writeln!(text, "ranges {}", s.ranges_mm.iter().map(|r| r.to_string()).collect::<Vec<_>>().join(" ")).unwrap();
    }
    let mut gz = flate2::write::GzEncoder::new(std::fs::File::create(out).unwrap(), flate2::Compression::best());
    gz.write_all(text.as_bytes()).unwrap();
    gz.finish().unwrap();
}
