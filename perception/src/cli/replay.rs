//! `perception replay <file.mcap>`: re-runs the pipeline on a recording's scans and checks that
//! every pose fix comes out bit for bit as recorded (the work is in [`perception::replay`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use perception::replay::{load, replay, Recording, ReplayReport};
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::load_map;

/// Arguments of `perception replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (`robot record` / `robot run --record`).
    pub file: PathBuf,
    /// The config directory the run used (`robot run --config-dir`): attached configs are read
    /// as if they lay there, so relative paths such as the map resolve as in the run (default:
    /// `$ROBOT_CONFIG_DIR`, else `./configs`, else `/etc/robot`).
    #[arg(long)]
    pub config_dir: Option<PathBuf>,
    /// perception.toml the run used (default: the one attached to the recording, else the
    /// config directory's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// robot.toml the run used (default: attached, else the config directory's).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The config `file` from `--config`/`--robot` when given (with a note when the recording holds
/// a different one), else the recording's attached copy read as if it lay in the config
/// directory (where `robot run` took it from, so relative paths like the map resolve the same),
/// else `<config dir>/<file>`.
fn pick<T>(recording: &Recording, given: Option<&Path>, dir: Option<&Path>, file: &str) -> Result<(PathBuf, T)>
where
    T: serde::de::DeserializeOwned + config::Validate,
{
    let attached_name = format!("configs/{file}");
    if let Some(path) = given {
        let text = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        if recording.attachment(&attached_name).is_some_and(|a| a != text.as_slice()) {
            eprintln!("perception replay: note: {} differs from the recording's {attached_name}", path.display());
        }
        return Ok((path.to_path_buf(), config::load(path)?));
    }
    let default = config::config_dir(dir)?.join(file);
    match recording.attached_config(&attached_name, &default)? {
        Some(value) => Ok((default, value)),
        None => Ok((default.clone(), config::load(&default)?)),
    }
}

/// Replays, prints the report, and fails unless every fix was reproduced exactly.
pub fn run(args: Args) -> Result<()> {
    let recording = load(&args.file)?;
    if let Some(warning) = &recording.warning {
        eprintln!("perception replay: warning: {warning}");
    }
    let (config_path, config): (PathBuf, PerceptionConfig) = pick(&recording, args.config.as_deref(), args.config_dir.as_deref(), "perception.toml")?;
    let (_, robot): (PathBuf, RobotConfig) = pick(&recording, args.robot.as_deref(), args.config_dir.as_deref(), "robot.toml")?;
    let grid = match recording.attached_map()? {
        Some(grid) => grid,
        None => load_map(&config.map_yaml(config_path.parent().unwrap_or(Path::new("."))))?.1,
    };
    let report = replay(&recording, &grid, &config, &robot)?;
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
