//! `robot map build <LOG> -o <DIR> [--resolution M] [--json]`: a map_server map from a drive's
//! log (issue #12). The work is perception's library (`perception::slam::session::run_log`, the
//! same call `perception bench slam` makes); this file reads arguments, shows progress, writes.

use std::io::IsTerminal as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use shared_types::Pose2;

use perception::slam::output::{write_outputs, Outputs};
use perception::slam::session::run_log;
use perception::slam::SlamConfig;

/// Map subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum MapCommand {
    /// Build a map from one of our MCAP recordings or a CARMEN log (.clf/.log, plain or gzipped).
    Build(BuildArgs),
    /// Launch the system in mapping mode and record a drive (drive it with `robot teleop`).
    Record(crate::map_record::RecordArgs),
    /// Compare a built map with the true one: wall coverage and occupied cells in free space.
    Compare(CompareArgs),
}

/// Arguments of `robot map compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The built map's YAML (its folder's `trajectory.txt`, if any, gives the built start pose).
    built: PathBuf,
    /// The true map's YAML.
    truth: PathBuf,
    /// The true pose `x,y,θ` (m, m, rad) of the robot at the built map's first scan.
    #[arg(long, value_name = "X,Y,THETA", allow_hyphen_values = true)]
    start: String,
    /// Wall-coverage radius in built cells.
    #[arg(long, default_value_t = 2.0)]
    tolerance_cells: f64,
    /// Also draw the differences on the true grid (PNG, 2 px per true cell): true walls black
    /// (blue where no built wall is within the tolerance), built occupied in true free orange
    /// (within a built cell of a true wall) or red (farther), built unknown in true free yellow.
    #[arg(long, value_name = "FILE")]
    diff_png: Option<PathBuf>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Arguments of `robot map build`.
#[derive(Debug, clap::Args)]
pub struct BuildArgs {
    /// The log: an MCAP recording (`robot map record`, `robot record`) or CARMEN (`RAWLASER1`,
    /// `FLASER`, `ROBOTLASER1` with `ODOM`), plain or gzipped.
    log: PathBuf,
    /// Output folder (created; map.yaml, map.pgm, trajectory.txt, map.png, report.json).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Grid resolution (m).
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Laser mount `x,y,yaw` in `base` (m, m, rad) for scans that carry none (RAWLASER1).
    #[arg(long, value_name = "X,Y,YAW", default_value = "0,0,0")]
    laser: String,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

fn parse_mount(text: &str) -> Result<Pose2> {
    parse_pose("--laser", text)
}

/// `x,y,θ` given to `flag`.
fn parse_pose(flag: &str, text: &str) -> Result<Pose2> {
    let v: Vec<f64> = text.split(',').map(|t| t.trim().parse::<f64>()).collect::<Result<_, _>>().with_context(|| format!("{flag} `{text}` is not x,y,yaw"))?;
    match v[..] {
        [x, y, yaw] if v.iter().all(|a| a.is_finite()) => Ok(Pose2::new(x, y, yaw)),
        _ => bail!("{flag} `{text}` is not three finite numbers x,y,yaw"),
    }
}

/// Runs a map subcommand.
pub fn map_command(prefix: &str, command: &MapCommand) -> Result<()> {
    match command {
        MapCommand::Build(args) => build(args),
        MapCommand::Record(args) => crate::map_record::record_command(prefix, args),
        MapCommand::Compare(args) => compare(args),
    }
}

/// The built map's first pose: the first line `t x y θ` of `trajectory.txt` beside its YAML
/// (the origin when there is none, as for a map made elsewhere).
fn built_start(built_yaml: &std::path::Path) -> Result<Pose2> {
    let path = built_yaml.with_file_name("trajectory.txt");
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(Pose2::default()) };
    let Some(line) = text.lines().find(|l| !l.trim().is_empty() && !l.starts_with('#')) else { return Ok(Pose2::default()) };
    let v: Vec<f64> = line.split_whitespace().map(str::parse).collect::<Result<_, _>>().with_context(|| format!("{}:1: not `t x y θ`", path.display()))?;
    match v[..] {
        [_, x, y, theta] if v.iter().all(|a| a.is_finite()) => Ok(Pose2::new(x, y, theta)),
        _ => bail!("{}: first line is not four finite numbers `t x y θ`", path.display()),
    }
}

fn compare(args: &CompareArgs) -> Result<()> {
    let start = parse_pose("--start", &args.start)?;
    if !(args.tolerance_cells.is_finite() && args.tolerance_cells >= 0.0) {
        bail!("--tolerance-cells {}: expected a number ≥ 0", args.tolerance_cells);
    }
    let (_, built) = shared_types::map::load_map(&args.built).with_context(|| format!("{}: cannot load the built map", args.built.display()))?;
    let (_, truth) = shared_types::map::load_map(&args.truth).with_context(|| format!("{}: cannot load the true map", args.truth.display()))?;
    let true_from_built = start.compose(&built_start(&args.built)?.inverse());
    let c = perception::slam::compare::compare(&built, &truth, true_from_built, args.tolerance_cells);
    if let Some(path) = &args.diff_png {
        let png = perception::slam::compare::diff_png(&built, &truth, true_from_built, args.tolerance_cells, 2).map_err(|e| anyhow::anyhow!("{}: cannot encode the picture: {e}", path.display()))?;
        std::fs::write(path, png).with_context(|| format!("{}: cannot write the difference picture", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&c)?);
    } else {
        println!(
            "true wall cells covered within {} cells: {:.1} % ({}/{}); built occupied in true free space: {:.2} % ({}/{}, {} more than a cell from a true wall; by the cell centre alone {:.2} %)",
            c.tolerance_cells,
            100.0 * c.wall_coverage,
            c.true_wall_covered,
            c.true_wall_cells,
            100.0 * c.occupied_in_free,
            c.built_occupied_in_free,
            c.built_occupied,
            c.built_occupied_in_free_far,
            100.0 * c.occupied_centre_in_free
        );
    }
    Ok(())
}

fn build(args: &BuildArgs) -> Result<()> {
    if !(args.resolution.is_finite() && (0.005..=1.0).contains(&args.resolution)) {
        bail!("--resolution {} m: expected 0.005 … 1.0", args.resolution);
    }
    let mount = parse_mount(&args.laser)?;
    // Fail on an unwritable DIR before minutes of work, not after.
    std::fs::create_dir_all(&args.output).with_context(|| format!("{}: cannot create the output folder", args.output.display()))?;
    let probe = args.output.join(format!(".map-build-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("{}: output folder is not writable", args.output.display()))?;
    let _ = std::fs::remove_file(&probe);

    let config = SlamConfig::for_resolution(args.resolution);
    let bar = if std::io::stderr().is_terminal() && !args.json {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} scans  {elapsed} (eta {eta})").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
        Some(bar)
    } else {
        None
    };
    let session = run_log(&args.log, &config, mount, &mut |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            if done.is_multiple_of(20) || done == total {
                bar.set_position(done as u64);
            }
        }
    })?;
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    // The operator sees what was skipped without RUST_LOG (the report lists every line).
    for bad in session.bad_lines.iter().take(10) {
        eprintln!("robot: warning: {}:{}: skipped: {}", args.log.display(), bad.line, bad.reason);
    }
    if session.bad_lines.len() > 10 {
        eprintln!("robot: warning: {} more bad lines skipped (report.json lists them)", session.bad_lines.len() - 10);
    }
    let report = session.report(&args.log, &config);
    write_outputs(
        &args.output,
        &Outputs { grid: &session.grid, stamps: &session.stamps, poses: &session.result.poses, closures: &session.result.loop_closures, report: &report },
    )?;
    if args.json {
        println!("{report}");
    } else {
        let s = &session.result.stats;
        println!(
            "{}: {} scans, {} submaps, {} loop closures ({} rejected), {} doubtful scans, {} bad lines; {:.1} s ({:.1}× real time) → {}",
            args.log.display(),
            s.scans,
            s.submaps,
            s.loop_closures,
            s.loop_rejected,
            s.doubtful_scans,
            session.bad_lines.len(),
            session.wall_s,
            session.realtime_factor(),
            args.output.display()
        );
    }
    Ok(())
}
