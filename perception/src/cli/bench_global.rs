//! `perception bench global`: global localisation (issue 13) on every scan of a CARMEN log with
//! `TRUEPOS`, no initial pose, timed per scan, printed as one JSON object. A claimed pose within
//! 5 cm and 2° of the truth is a success, any other claim is wrong; refusals are counted as
//! ambiguous or rejected (cannot localise), never as either.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use serde_json::json;
use shared_types::carmen::{read_log, scans_with_truth};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;
use shared_types::Pose2;

use perception::global::{GlobalLocalizer, GlobalParams, NotLocalized};
use perception::localize::{LocalizeParams, ScanGeometry};

/// A claim this close to the truth is a success (issue 13).
const SUCCESS_M: f64 = 0.05;
/// … and this close in heading (rad).
const SUCCESS_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// map_server YAML to localise on.
    #[arg(long)]
    map: PathBuf,
    /// CARMEN log with a `TRUEPOS` before every laser line.
    #[arg(long)]
    log: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Perception config (filters, ICP of the refinement).
    #[arg(long, default_value = "configs/perception.toml")]
    config: PathBuf,
    /// Robot config (laser mount).
    #[arg(long, default_value = "configs/robot.toml")]
    robot: PathBuf,
    /// Only the first N scans.
    #[arg(long)]
    limit: Option<usize>,
    /// Print one line per scan to stderr (outcome, error, time).
    #[arg(long)]
    trace: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let perception: PerceptionConfig = config::load(&args.config)?;
    let base_from_laser = config::load::<RobotConfig>(&args.robot)?.laser.base_from_laser();
    let (_, grid) = load_map(&args.map)?;
    let build = Instant::now();
    let mut global = GlobalLocalizer::new(&grid, LocalizeParams::from(&perception), base_from_laser, GlobalParams::default())
        .with_context(|| format!("map {}", args.map.display()))?;
    let build_ms = build.elapsed().as_secs_f64() * 1e3;
    let mut scans = scans_with_truth(read_log(&args.log)?);
    scans.truncate(args.limit.unwrap_or(usize::MAX));
    if scans.is_empty() {
        bail!("{}: no laser scans", args.log.display());
    }
    let (mut wall_ms, mut cpu_ms, mut scored) = (Vec::new(), Vec::new(), Vec::new());
    let (mut success, mut wrong, mut ambiguous, mut rejected, mut ambiguous_right) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let (mut success_before_refine, mut success_sub_cell, mut claim_trans, mut claim_rot) = (0usize, 0usize, Vec::new(), Vec::new());
    for (i, (scan, truth)) in scans.iter().enumerate() {
        let Some(truth) = truth else { bail!("scan {i}: no TRUEPOS before it") };
        let geometry = ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range };
        let (start, cpu_start) = (Instant::now(), thread_cpu_ms());
        let outcome = global.localize(&scan.ranges, &geometry).with_context(|| format!("scan {i}"))?;
        wall_ms.push(start.elapsed().as_secs_f64() * 1e3);
        cpu_ms.push(thread_cpu_ms() - cpu_start);
        scored.push(outcome.stats.map_or(0.0, |s| s.scored as f64));
        let verdict = match &outcome.result {
            Ok(fix) => {
                let (d, a) = error(&fix.pose, truth);
                claim_trans.push(d);
                claim_rot.push(a);
                let (sd, sa) = error(&fix.search.pose, truth);
                success_before_refine += usize::from(sd <= SUCCESS_M && sa <= SUCCESS_RAD);
                let (fd, fa) = error(&fix.sub_cell.pose, truth);
                success_sub_cell += usize::from(fd <= SUCCESS_M && fa <= SUCCESS_RAD);
                if d <= SUCCESS_M && a <= SUCCESS_RAD {
                    success += 1;
                    format!("success ({} candidates, beams {:.3}, eigen {:.4}, icp degenerate {})", fix.candidates, fix.beams.agreement(), fix.sub_cell.eigen_ratio, fix.refined.degenerate)
                } else {
                    wrong += 1;
                    format!("WRONG by {d:.3} m {:.2}° ({} candidates, beams {:.3}, search off {sd:.3} m {:.2}°, sub-cell off {fd:.3} m {:.2}°, eigen {:.4}, icp degenerate {})", a.to_degrees(), fix.candidates, fix.beams.agreement(), sa.to_degrees(), fa.to_degrees(), fix.sub_cell.eigen_ratio, fix.refined.degenerate)
                }
            }
            Err(NotLocalized::Ambiguous { best, alternative }) => {
                ambiguous += 1;
                let (d, a) = error(&best.search.pose, truth);
                let (d2, a2) = error(&alternative.search.pose, truth);
                // Either candidate at the truth: the refusal was between the true place and a twin.
                ambiguous_right += usize::from((d <= 0.15 && a <= 0.05) || (d2 <= 0.15 && a2 <= 0.05));
                format!(
                    "ambiguous: best {:.3}/{:.3} off {d:.2} m {:.1}°, alternative {:.3}/{:.3} off {d2:.2} m {:.1}°",
                    best.search.score,
                    best.agreement(),
                    a.to_degrees(),
                    alternative.search.score,
                    alternative.agreement(),
                    a2.to_degrees()
                )
            }
            Err(NotLocalized::RefinementRejected { refined: Some(icp), why, .. }) => {
                rejected += 1;
                let (d, a) = error(&icp.pose, truth);
                format!("cannot localise: refinement rejected ({why}), its pose off {d:.3} m {:.2}°, RMS {:.1} mm, {} inliers", a.to_degrees(), icp.rms_m * 1e3, icp.inliers)
            }
            Err(other) => {
                rejected += 1;
                other.to_string()
            }
        };
        if args.trace {
            let verdict = if verdict.starts_with("success") {
                verdict
            } else {
                let d = global.diagnose(*truth, &scan.ranges, &geometry).with_context(|| format!("scan {i}"))?;
                format!("{verdict}; at the truth: {} points ({} searched), score {:.3}, standing space {}, beams {:.3}", d.points, d.search_points, d.score, d.free, d.beams.agreement())
            };
            eprintln!("scan {i}: truth ({:.2}, {:.2}, {:.1}°) {verdict} [{:.1} ms, {} scored]", truth.x, truth.y, truth.theta.to_degrees(), wall_ms[i], scored[i]);
        }
    }
    let report = json!({
        "scans": scans.len(),
        "success": success,
        "wrong": wrong,
        "ambiguous": ambiguous,
        "median_ms": percentile(&mut wall_ms.clone(), 0.5),
        "p99_ms": percentile(&mut wall_ms.clone(), 0.99),
        "max_ms": percentile(&mut wall_ms, 1.0),
        "cpu_median_ms": percentile(&mut cpu_ms.clone(), 0.5),
        "cpu_p99_ms": percentile(&mut cpu_ms, 0.99),
        "rejected": rejected,
        "ambiguous_with_truth_a_candidate": ambiguous_right,
        "success_before_refinement": success_before_refine,
        "success_after_sub_cell": success_sub_cell,
        "claim_trans_err_m_median": percentile(&mut claim_trans, 0.5),
        "claim_rot_err_deg_median": percentile(&mut claim_rot, 0.5).map(f64::to_degrees),
        "candidates_scored_median": percentile(&mut scored, 0.5),
        "precompute_ms": build_ms,
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}

fn error(pose: &Pose2, truth: &Pose2) -> (f64, f64) {
    (pose.distance_to(truth), wrap_angle(pose.theta - truth.theta).abs())
}

/// CPU time of this thread (ms), beside the wall clock on a shared machine.
fn thread_cpu_ms() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant Linux knows.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 / 1e6
}

/// Nearest-rank percentile; `None` for no values.
fn percentile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_unstable_by(f64::total_cmp);
    let rank = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
    Some(values[rank - 1])
}
