//! `perception bench localize`: localisation on a CARMEN log, timed per scan (thesis §6), printed
//! as one JSON object. Against a map (truth from `TRUEPOS` when present), or scan to scan for real
//! logs without a map, compared with the wheel odometry.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use shared_types::carmen::{read_log, Entry, LaserScan};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::geometry::wrap_angle;
use shared_types::map::load_map;
use shared_types::Pose2;

use perception::global::{GlobalLocalizer, GlobalParams};
use perception::localize::{map_cloud, FewPointProof, LocalizeParams, Localizer, Metric, ScanGeometry, ScanOdometer};

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// map_server YAML to localise on (not needed with --scan-to-scan).
    #[arg(long)]
    map: Option<PathBuf>,
    /// CARMEN log (`ODOM`, optional `TRUEPOS`, `RAWLASER1`/`FLASER`).
    #[arg(long)]
    log: PathBuf,
    /// Initial guess = preceding TRUEPOS moved by <metres> in a random direction and turned by
    /// ±<degrees> (fixed seed), instead of the preceding ODOM.
    #[arg(long, value_name = "METRES,DEGREES")]
    perturb: Option<String>,
    /// Run the log this many times (more timing samples; the perturbations differ per pass).
    #[arg(long, default_value_t = 1)]
    repeat: u32,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Match each scan to the previous one instead of a map, guessing from the ODOM increments.
    #[arg(long)]
    scan_to_scan: bool,
    /// Perception config (filters, obstacle filter, ICP).
    #[arg(long, default_value = "configs/perception.toml")]
    config: PathBuf,
    /// Robot config (laser mount).
    #[arg(long, default_value = "configs/robot.toml")]
    robot: PathBuf,
    /// Laser mount `x,y,yaw` in `base` (m, m, rad), overriding the robot config (the
    /// mines-exp1 laser sits 0.145 m ahead of the axle).
    #[arg(long, value_name = "X,Y,YAW")]
    laser: Option<String>,
    /// ICP metric: point-to-line (default) or point-to-point (the thesis).
    #[arg(long, value_enum, default_value_t = MetricArg::PointToLine)]
    metric: MetricArg,
    /// Print one line per scan to stderr (points, inliers, match, error).
    #[arg(long)]
    trace: bool,
    /// Seed of the perturbations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// `--metric`: the closed set of ICP metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum MetricArg {
    /// Gauss–Newton on the map's normals.
    PointToLine,
    /// SVD on nearest points (thesis §6.2).
    PointToPoint,
}

/// A scan counts as `converged` (right) within these of the truth; `within_2cm` and
/// `accepted_wrong_5cm` are the issue-18 figures.
const RIGHT_M: f64 = 0.01;
const RIGHT_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
const WITHIN_2CM_M: f64 = 0.02;
const WITHIN_2CM_RAD: f64 = std::f64::consts::PI / 180.0;
const WRONG_M: f64 = 0.05;

/// Bins of the final match error (m) for the `error_table` (the table of issue 18): per bin, the
/// scans whose match (accepted or not) ended there and how many of them were accepted.
const ERROR_BINS_M: [(f64, &str); 4] = [(0.01, "<=1cm"), (0.05, "1-5cm"), (0.25, "5-25cm"), (f64::INFINITY, ">25cm")];

/// One scan of the log with the poses that preceded it.
struct Sample {
    scan: LaserScan,
    odom: Option<Pose2>,
    truth: Option<Pose2>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let perception: PerceptionConfig = config::load(&args.config)?;
    let base_from_laser = match &args.laser {
        Some(text) => {
            let v = parse_numbers(text, 3).with_context(|| format!("--laser `{text}`"))?;
            Pose2::new(v[0], v[1], v[2])
        }
        None => config::load::<RobotConfig>(&args.robot)?.laser.base_from_laser(),
    };
    let perturb = match &args.perturb {
        Some(text) => {
            let v = parse_numbers(text, 2).with_context(|| format!("--perturb `{text}`"))?;
            Some((v[0], v[1].to_radians()))
        }
        None => None,
    };
    if args.repeat == 0 {
        bail!("--repeat must be ≥ 1");
    }
    let samples = samples(&args)?;
    let mut params = LocalizeParams::from(&perception);
    params.metric = match args.metric {
        MetricArg::PointToLine => Metric::PointToLine,
        MetricArg::PointToPoint => Metric::PointToPoint,
    };
    let report = if args.scan_to_scan {
        if perturb.is_some() {
            bail!("--perturb needs a map and TRUEPOS; it does not apply to --scan-to-scan");
        }
        scan_to_scan(&samples, params, base_from_laser, args.repeat, args.trace)?
    } else {
        let Some(map_yaml) = &args.map else { bail!("--map is required (or use --scan-to-scan)") };
        let (_, grid) = load_map(map_yaml)?;
        let map = map_cloud(&grid).with_context(|| format!("map {}", map_yaml.display()))?;
        // As `perception run` tracks: scans under the gate's 50 points go to the few-point proof.
        let global = GlobalLocalizer::new(&grid, params.clone(), base_from_laser, GlobalParams::default()).with_context(|| format!("map {}", map_yaml.display()))?;
        let localizer = Localizer::new(map, params, base_from_laser).with_few_point_proof(FewPointProof::new(global));
        against_map(&samples, localizer, perturb, args.repeat, args.seed, args.trace)?
    };
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}

fn parse_numbers(text: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let v = text.split(',').map(|s| s.trim().parse::<f64>().with_context(|| format!("`{s}` is not a number"))).collect::<anyhow::Result<Vec<f64>>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        bail!("expected {n} finite comma-separated numbers");
    }
    Ok(v)
}

fn samples(args: &Args) -> anyhow::Result<Vec<Sample>> {
    let mut odom = None;
    let mut truth = None;
    let mut out = Vec::new();
    for entry in read_log(&args.log)? {
        match entry {
            Entry::Odom { pose, .. } => odom = Some(pose),
            Entry::TruePos { truth: t, .. } => truth = Some(t),
            Entry::Laser(scan) => out.push(Sample { odom: odom.or(scan.poses.map(|p| p.1)), truth, scan }),
        }
    }
    if out.is_empty() {
        bail!("{}: no laser scans", args.log.display());
    }
    Ok(out)
}

fn geometry(scan: &LaserScan) -> ScanGeometry {
    ScanGeometry { start_angle: scan.start_angle, angle_increment: scan.angle_increment, max_range: scan.max_range }
}

fn against_map(samples: &[Sample], mut localizer: Localizer, perturb: Option<(f64, f64)>, repeat: u32, seed: u64, trace: bool) -> anyhow::Result<Value> {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut times, mut iterations, mut trans, mut rot) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut cpu = Vec::new();
    // Errors are over accepted scans only; rejected scans are counted apart (issue 16).
    let (mut icp_converged, mut rejected) = (0usize, 0usize);
    let (mut right, mut within_2cm, mut accepted_wrong_5cm) = (0usize, 0usize, 0usize);
    let mut bins = [(0usize, 0usize); ERROR_BINS_M.len()];
    let has_truth = samples.iter().all(|s| s.truth.is_some());
    for _ in 0..repeat {
        for (i, s) in samples.iter().enumerate() {
            if perturb.is_some() {
                // Perturbed guesses are unrelated poses: no scan's obstacle filter may use the
                // previous one as if the robot had come from there.
                localizer.forget_previous();
            }
            let guess = match perturb {
                Some((distance, angle)) => {
                    let Some(truth) = s.truth else { bail!("scan {i}: --perturb needs a TRUEPOS before every scan") };
                    let direction = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                    let turn = if rng.random::<bool>() { angle } else { -angle };
                    Pose2::new(truth.x + distance * direction.cos(), truth.y + distance * direction.sin(), wrap_angle(truth.theta + turn))
                }
                None => s.odom.with_context(|| format!("scan {i}: no ODOM before it"))?,
            };
            let (start, cpu_start) = (Instant::now(), thread_cpu_us());
            let outcome = localizer.process(&s.scan.ranges, &geometry(&s.scan), guess).with_context(|| format!("scan {i}"))?;
            times.push(start.elapsed().as_secs_f64() * 1e6);
            cpu.push(thread_cpu_us() - cpu_start);
            if let Some(r) = outcome.icp {
                iterations.push(f64::from(r.iterations));
                icp_converged += usize::from(r.converged);
            }
            rejected += usize::from(!outcome.localized);
            // The match's own pose (the guess when no match was tried), judged against the truth.
            let matched = outcome.icp.map_or(guess, |r| r.pose);
            let error = s.truth.map(|t| (matched.distance_to(&t), wrap_angle(matched.theta - t.theta).abs()));
            if let (true, Some((d, _))) = (has_truth, error) {
                if let Some(bin) = ERROR_BINS_M.iter().position(|&(limit, _)| d <= limit) {
                    bins[bin].0 += 1;
                    bins[bin].1 += usize::from(outcome.localized);
                }
            }
            if trace {
                eprintln!(
                    "scan {i}: points {} matched {} obstacles {} localized {} {} icp {:?} error {error:?} {:.0} us",
                    outcome.points_in_base.len(),
                    outcome.matched_in_base.len(),
                    outcome.obstacles_in_map.len(),
                    outcome.localized,
                    outcome.refined.map_or_else(
                        || "no match".to_string(),
                        |m| format!(
                            "[{}; sd {:.1} mm {:.2}°, ratio {:.3}, cost {:.2e} guess {:.2e}]",
                            m.rejection.map_or_else(|| "accepted".to_string(), |r| r.to_string()),
                            m.sd_m * 1e3,
                            m.sd_rad.to_degrees(),
                            m.eigen_ratio,
                            m.cost,
                            m.guess_cost
                        )
                    ),
                    outcome.icp.map(|r| (r.pose, r.rms_m, r.inliers, r.iterations, r.converged)),
                    times.last().copied().unwrap_or_default()
                );
            }
            if let (true, Some(truth), true) = (has_truth, s.truth, outcome.localized) {
                let (d, a) = (outcome.pose_in_map.distance_to(&truth), wrap_angle(outcome.pose_in_map.theta - truth.theta).abs());
                trans.push(d);
                rot.push(a);
                right += usize::from(d <= RIGHT_M && a <= RIGHT_RAD);
                within_2cm += usize::from(d <= WITHIN_2CM_M && a <= WITHIN_2CM_RAD);
                accepted_wrong_5cm += usize::from(d > WRONG_M);
            }
        }
    }
    let scans = times.len();
    let accepted = scans - rejected;
    let mut report = timing(&times, &cpu, &iterations, icp_converged, rejected);
    report["icp_converged"] = json!(icp_converged);
    report["accepted"] = json!(accepted);
    report["accepted_fraction"] = fraction(accepted, scans);
    if has_truth {
        report["converged"] = json!(right);
        report["within_2cm"] = json!(within_2cm);
        report["within_2cm_fraction"] = fraction(within_2cm, accepted);
        report["accepted_wrong_5cm"] = json!(accepted_wrong_5cm);
        report["accepted_wrong_5cm_fraction"] = fraction(accepted_wrong_5cm, accepted);
        let table: serde_json::Map<String, Value> =
            ERROR_BINS_M.iter().zip(bins).map(|(&(_, name), (n, a))| (name.to_string(), json!({ "scans": n, "accepted": a }))).collect();
        report["error_table"] = Value::Object(table);
    } else {
        // Without TRUEPOS nothing says whether a match is right.
        for key in ["converged", "within_2cm", "within_2cm_fraction", "accepted_wrong_5cm", "accepted_wrong_5cm_fraction"] {
            report[key] = Value::Null;
        }
    }
    report["trans_err_m_median"] = percentile(&trans, 0.5);
    report["trans_err_m_p95"] = percentile(&trans, 0.95);
    report["rot_err_rad_median"] = percentile(&rot, 0.5);
    report["rot_err_rad_p95"] = percentile(&rot, 0.95);
    Ok(report)
}

fn scan_to_scan(samples: &[Sample], params: LocalizeParams, base_from_laser: Pose2, repeat: u32, trace: bool) -> anyhow::Result<Value> {
    let (mut times, mut iterations, mut rms) = (Vec::new(), Vec::new(), Vec::new());
    let mut cpu = Vec::new();
    let (mut converged, mut rejected) = (0usize, 0usize);
    let mut last = Pose2::default();
    let (mut icp_path, mut odom_path) = (0.0, 0.0);
    let start_pose = samples[0].odom.unwrap_or_default();
    let end_odom = samples.last().and_then(|s| s.odom).unwrap_or_default();
    for _ in 0..repeat {
        let mut odometer = ScanOdometer::new(params.clone(), base_from_laser, start_pose);
        (icp_path, odom_path) = (0.0, 0.0);
        let mut previous: Option<&Sample> = None;
        for (i, s) in samples.iter().enumerate() {
            let guess = match (previous.and_then(|p| p.odom), s.odom) {
                (Some(a), Some(b)) => {
                    odom_path += a.distance_to(&b);
                    a.inverse().compose(&b)
                }
                _ => Pose2::default(),
            };
            let (started, cpu_start) = (Instant::now(), thread_cpu_us());
            let step = odometer.step(&s.scan.ranges, &geometry(&s.scan), guess).with_context(|| format!("scan {i}"))?;
            times.push(started.elapsed().as_secs_f64() * 1e6);
            cpu.push(thread_cpu_us() - cpu_start);
            icp_path += step.motion.x.hypot(step.motion.y);
            if let Some(r) = step.icp {
                iterations.push(f64::from(r.iterations));
                converged += usize::from(r.converged);
                rejected += usize::from(!r.accepted);
                if r.rms_m.is_finite() {
                    rms.push(r.rms_m);
                }
            }
            if trace {
                eprintln!("scan {i}: guess {guess:?} motion {:?} icp {:?} pose {:?}", step.motion, step.icp, step.pose);
            }
            last = step.pose;
            previous = Some(s);
        }
    }
    let mut report = timing(&times, &cpu, &iterations, converged, rejected);
    for key in ["trans_err_m_median", "trans_err_m_p95", "rot_err_rad_median", "rot_err_rad_p95"] {
        report[key] = Value::Null;
    }
    // No truth scan to scan: ICP's own flag only.
    report["icp_converged"] = report["converged"].clone();
    report["converged"] = Value::Null;
    report["matches"] = json!(rms.len());
    report["rms_m_median"] = percentile(&rms, 0.5);
    report["rms_m_p95"] = percentile(&rms, 0.95);
    report["path_m_icp"] = json!(icp_path);
    report["path_m_odom"] = json!(odom_path);
    report["final_pose_icp"] = json!([last.x, last.y, last.theta]);
    report["final_pose_odom"] = json!([end_odom.x, end_odom.y, end_odom.theta]);
    report["final_diff_m"] = json!(last.distance_to(&end_odom));
    report["final_diff_rad"] = json!(wrap_angle(last.theta - end_odom.theta));
    Ok(report)
}

/// `part / whole`, null for an empty whole.
fn fraction(part: usize, whole: usize) -> Value {
    if whole == 0 {
        Value::Null
    } else {
        json!(part as f64 / whole as f64)
    }
}

/// The listed fields first; `cpu_*_us` (thread CPU time) are extra. `converged` is ICP's own flag
/// here; against a map with truth it is replaced by "within 1 cm and 0.5° of the truth".
fn timing(times: &[f64], cpu: &[f64], iterations: &[f64], converged: usize, rejected: usize) -> Value {
    json!({
        "cpu_median_us": percentile(cpu, 0.5),
        "cpu_p99_us": percentile(cpu, 0.99),
        "scans": times.len(),
        "median_us": percentile(times, 0.5),
        "p99_us": percentile(times, 0.99),
        "max_us": percentile(times, 1.0),
        "iterations_median": percentile(iterations, 0.5),
        "converged": converged,
        "rejected": rejected,
    })
}

/// CPU time of this thread (µs): unlike the wall clock it does not count the time other processes
/// on a shared machine hold the core, so both are reported.
fn thread_cpu_us() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant Linux knows.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 * 1e6 + ts.tv_nsec as f64 / 1e3
}

/// Nearest-rank percentile (`shared_types::stats`); null for no values.
fn percentile(values: &[f64], q: f64) -> Value {
    shared_types::stats::percentile(values, q).map_or(Value::Null, |v| json!(v))
}
