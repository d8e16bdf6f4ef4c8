//! `perception replay <file.mcap>`: re-runs the pipeline on a recording's scans and checks that
//! every pose fix comes out bit for bit as recorded (the work is in [`perception::replay`]).

use std::path::PathBuf;

use anyhow::{Context, Result};
use perception::replay::{load, replay, ReplayReport};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::load_map;

/// Arguments of `perception replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (`robot record` / `robot run --record`).
    pub file: PathBuf,
    /// perception.toml the run used (default: `configs/fast/`, what `robot run` uses by default).
    #[arg(long, default_value_os_t = config::repo_configs_dir().join("fast").join("perception.toml"))]
    pub config: PathBuf,
    /// robot.toml the run used.
    #[arg(long, default_value_os_t = config::repo_configs_dir().join("fast").join("robot.toml"))]
    pub robot: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Replays, prints the report, and fails unless every fix was reproduced exactly.
pub fn run(args: Args) -> Result<()> {
    let config: PerceptionConfig = config::load(&args.config)?;
    let robot: RobotConfig = config::load(&args.robot)?;
    let base_dir = args.config.parent().unwrap_or(std::path::Path::new("."));
    let (_, grid) = load_map(&config.map_yaml(base_dir))?;
    let recording = load(&args.file)?;
    if let Some(warning) = &recording.warning {
        eprintln!("perception replay: warning: {warning}");
    }
    let report = replay(&recording, &grid, &config, &robot).with_context(|| format!("{}", args.file.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    anyhow::ensure!(
        report.is_exact(),
        "{}: {} of {} recorded pose fixes not reproduced exactly ({} mismatches, max difference {:e}); were --config/--robot the run's?",
        args.file.display(),
        report.fixes_recorded - report.fixes_reproduced.min(report.fixes_recorded),
        report.fixes_recorded,
        report.mismatches.len(),
        report.max_difference
    );
    Ok(())
}

fn print_text(r: &ReplayReport) {
    println!("scans                 {} ({} before an initial pose)", r.scans, r.scans_without_pose);
    println!("fixes recorded        {}", r.fixes_recorded);
    println!("fixes reproduced      {} (bit-identical)", r.fixes_reproduced);
    println!("mismatches            {} (max difference {:e} m/rad)", r.mismatches.len(), r.max_difference);
    if r.fixes_without_scan + r.recorded_inconsistent + r.guess_inconsistent > 0 {
        println!(
            "recording gaps        {} fixes without their scan, {} fix/scan disagreements, {} guesses unlike the command timing",
            r.fixes_without_scan, r.recorded_inconsistent, r.guess_inconsistent
        );
    }
    for m in r.mismatches.iter().take(10) {
        println!("  scan {} ns: recorded {:?}, replayed {:?}", m.scan_stamp, m.recorded, m.replayed);
    }
}
