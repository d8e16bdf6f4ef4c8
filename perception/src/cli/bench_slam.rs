//! `perception bench slam`: the map builder on a CARMEN log, scored by the relative-pose metric of
//! Kümmerle et al. 2009 against a relations file, printed as one JSON object (issue #12).

use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;
use shared_types::Pose2;

use perception::slam::metric::{evaluate, read_relations};
use perception::slam::output::trajectory_text;
use perception::slam::session::{peak_rss_mb, run_log};
use perception::slam::SlamConfig;

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// CARMEN log (`.clf`/`.log`, plain or gzipped).
    #[arg(long)]
    log: PathBuf,
    /// Ground-truth relations (`t1 t2 x y z roll pitch yaw` per line).
    #[arg(long)]
    relations: PathBuf,
    /// Also write the trajectory (`t x y θ` per scan) here.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Laser mount `x,y,yaw` in `base` for scans that carry none (RAWLASER1).
    #[arg(long, value_name = "X,Y,YAW", default_value = "0,0,0")]
    laser: String,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Parses `x,y,yaw`.
pub fn parse_mount(text: &str) -> anyhow::Result<Pose2> {
    let v: Vec<f64> = text.split(',').map(|t| t.trim().parse::<f64>()).collect::<Result<_, _>>().with_context(|| format!("`{text}` is not x,y,yaw"))?;
    match v[..] {
        [x, y, yaw] if v.iter().all(|a| a.is_finite()) => Ok(Pose2::new(x, y, yaw)),
        _ => anyhow::bail!("`{text}` is not three finite numbers x,y,yaw"),
    }
}

/// Runs the benchmark.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mount = parse_mount(&args.laser).context("--laser")?;
    let relations = read_relations(&args.relations)?;
    let config = SlamConfig::default();
    let session = run_log(&args.log, &config, mount, &mut |_, _| {})?;
    let errors = evaluate(&session.trajectory(), &relations);
    if let Some(path) = &args.trajectory {
        std::fs::write(path, trajectory_text(&session.stamps, &session.result.poses)).with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if errors.relations_missing > 0 {
        tracing::warn!("{} of {} relations name a stamp not in the trajectory", errors.relations_missing, relations.len());
    }
    let out = json!({
        "trans_mean_m": errors.trans_mean_m,
        "trans_std_m": errors.trans_std_m,
        "rot_mean_deg": errors.rot_mean_deg,
        "rot_std_deg": errors.rot_std_deg,
        "relations_used": errors.relations_used,
        "scans": session.result.stats.scans,
        "loop_closures": session.result.stats.loop_closures,
        "wall_s": session.wall_s,
        "realtime_factor": session.realtime_factor(),
        "peak_rss_mb": peak_rss_mb(),
    });
    if args.json {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
        println!(
            "squared errors: trans {:.6} ± {:.6} m², rot {:.4} ± {:.4} deg²; relations missing {}; stats {}",
            errors.trans_sq_mean, errors.trans_sq_std, errors.rot_sq_mean, errors.rot_sq_std, errors.relations_missing,
            serde_json::to_string(&session.result.stats)?
        );
    }
    Ok(())
}
