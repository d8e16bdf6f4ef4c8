//! `sim`: the simulated hardware. `sim --scenario <toml>` runs it in real time; the subcommands
//! make datasets, run the encoder experiment and benchmark the hot paths.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Parser, Subcommand};

/// The simulated robot hardware: motor plant, world, lidar on a pty.
#[derive(Debug, Parser)]
#[command(name = "sim", args_conflicts_with_subcommands = true)]
struct Cli {
    /// Scenario to run in real time.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Run prefix of the channel names (`<prefix>/sim/motor`, …).
    #[arg(long, default_value = "")]
    prefix: String,
    /// Where to put the lidar pty's symlink, overriding the scenario's `emulator.link_path`
    /// (parallel runs each need their own).
    #[arg(long)]
    lidar_link: Option<PathBuf>,
    /// robot.toml to simulate instead of the scenario's `robot` (the launcher passes the one
    /// rt-loop and perception are configured with).
    #[arg(long)]
    robot: Option<PathBuf>,

    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write a CARMEN log of scans at random free poses.
    Dataset {
        /// Scenario (map, obstacles, lidar model).
        #[arg(long)]
        scenario: PathBuf,
        /// Number of poses.
        #[arg(long)]
        poses: usize,
        /// Seed of the poses and the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Range noise standard deviation (m); default: the scenario's `lidar.range_noise_m`.
        #[arg(long, allow_negative_numbers = true)]
        range_noise: Option<f64>,
        /// Maximum range (m); default: the scenario's `lidar.max_range_m`.
        #[arg(long, allow_negative_numbers = true)]
        max_range: Option<f64>,
        /// Output `.clf` file.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The thesis's encoder experiment: straight at one duty until the encoders report a distance.
    Drive {
        /// Scenario whose plant and robot to use (default: `scenarios/thesis_a_to_b.toml` in the
        /// config directory).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Duty on both wheels (0 ≤ duty < 0.5 drives forward).
        #[arg(long, allow_negative_numbers = true)]
        duty: f64,
        /// Encoder distance to stop at (m).
        #[arg(long, allow_negative_numbers = true)]
        encoder_distance: f64,
        /// Config directory whose `scenarios/thesis_a_to_b.toml` is the default scenario
        /// (default: `$ROBOT_CONFIG_DIR`, else `./configs`, else `/etc/robot`).
        #[arg(long)]
        config_dir: Option<PathBuf>,
        /// Seed of the lateral drift; default: the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Time one 682-beam raycast on the scenario's map and one plant step (use --release).
    Bench {
        /// Scenario (map, obstacles, plant); default: `scenarios/thesis_a_to_b.toml` in the config
        /// directory.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Config directory whose `scenarios/thesis_a_to_b.toml` is the default scenario
        /// (default: `$ROBOT_CONFIG_DIR`, else `./configs`, else `/etc/robot`).
        #[arg(long)]
        config_dir: Option<PathBuf>,
        /// Random free poses to cast from.
        #[arg(long, default_value_t = 2000)]
        poses: usize,
    },
}

/// `--scenario` when given, else the thesis scenario of the config directory (README: one rule
/// for every binary).
fn default_scenario(given: Option<PathBuf>, config_dir: Option<&std::path::Path>) -> anyhow::Result<PathBuf> {
    match given {
        Some(path) => Ok(path),
        None => Ok(shared_types::config::config_dir(config_dir)?.join("scenarios/thesis_a_to_b.toml")),
    }
}

fn main() -> anyhow::Result<()> {
    let cli: Cli = shared_types::cli::parse();
    // Diagnostics go to stderr through tracing (RUST_LOG, default info); stdout carries only the
    // commands' own output (the `sim: ready` line the launcher waits for, the bench figures).
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    shared_types::channel::init_iceoryx_logging();
    match cli.command {
        Some(Command::Dataset { scenario, poses, seed, range_noise, max_range, output }) => {
            let scenario = sim::scenario::Scenario::load(&scenario)?;
            let options = sim::dataset::DatasetOptions { poses, seed, range_noise_m: range_noise, max_range_m: max_range };
            let samples = sim::dataset::generate(&scenario, &options)?;
            let max_range = max_range.unwrap_or(scenario.file.lidar.max_range_m);
            let text = sim::dataset::to_log(&scenario, &options, &samples, max_range);
            std::fs::write(&output, text).with_context(|| format!("cannot write {}", output.display()))?;
            tracing::info!("sim dataset: {} scans written to {}", samples.len(), output.display());
            Ok(())
        }
        Some(Command::Drive { scenario, duty, encoder_distance, config_dir, seed, json }) => {
            let scenario = sim::scenario::Scenario::load(&default_scenario(scenario, config_dir.as_deref())?)?;
            let seed = seed.unwrap_or(scenario.file.seed);
            let r = sim::drive::drive(&scenario.robot, &scenario.file.plant, duty, encoder_distance, seed)?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                println!("duty {:.3}: encoders {:.3} m, true {:.3} m, lateral {:+.3} m", r.duty, r.encoder_distance_m, r.true_distance_m, r.lateral_m);
            }
            Ok(())
        }
        Some(Command::Bench { scenario, config_dir, poses }) => {
            let scenario = sim::scenario::Scenario::load(&default_scenario(scenario, config_dir.as_deref())?)?;
            let r = sim::bench::run(&scenario, poses)?;
            println!(
                "raycast (682 beams, {} poses on {}): mean {:.1} µs, median {:.1} µs, max {:.1} µs, best of 5 {:.1} µs\nplant step: {:.3} µs\nfootprint clearance: {:.1} µs",
                r.poses, scenario.file.map.display(), r.raycast_mean_us, r.raycast_median_us, r.raycast_max_us, r.raycast_best_of_5_us, r.plant_step_us, r.clearance_us
            );
            Ok(())
        }
        None => {
            let Some(path) = cli.scenario else {
                anyhow::bail!("give --scenario <toml> (or a subcommand; see --help)");
            };
            let mut scenario = sim::scenario::Scenario::load(&path)?;
            if let Some(robot) = &cli.robot {
                scenario = scenario.with_robot(shared_types::config::load(robot)?);
                scenario.check_poses()?;
            }
            if let Some(link) = cli.lidar_link {
                scenario.file.emulator.link_path = link;
            }
            sim::run::install_signal_handlers().context("cannot install SIGINT/SIGTERM handlers")?;
            let summary = sim::run::run(&scenario, &cli.prefix, &sim::run::STOP_REQUESTED, |link| {
                use std::io::Write as _;
                println!("sim: ready lidar={}", link.display());
                let _ = std::io::stdout().flush();
            })?;
            tracing::info!(
                "sim: stopped after {:.1} s: {} collisions, {} scans, {} duty samples ({} refused), {} late cycles",
                summary.duration_s,
                summary.collisions,
                summary.scans,
                summary.duties_received,
                summary.duties_refused,
                summary.overruns
            );
            Ok(())
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn drive_and_dataset_take_negative_numbers() {
        let cli: Cli = shared_types::cli::try_parse_from(["sim", "drive", "--duty", "-0.1", "--encoder-distance", "-1"]).unwrap();
        let Some(Command::Drive { duty, encoder_distance, .. }) = cli.command else { panic!("not drive") };
        assert_eq!((duty, encoder_distance), (-0.1, -1.0));
        let cli: Cli = shared_types::cli::try_parse_from(["sim", "dataset", "--scenario", "s.toml", "--poses", "3", "--range-noise", "-0.01", "-o", "x.clf"]).unwrap();
        let Some(Command::Dataset { range_noise, .. }) = cli.command else { panic!("not dataset") };
        assert_eq!(range_noise, Some(-0.01));
    }
}
