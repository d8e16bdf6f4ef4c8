//! `robot record -o run.mcap [--duration S]`: records until SIGINT/SIGTERM or the duration.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use super::RecordOptions;

/// Arguments of `robot record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The MCAP file to write (created or truncated).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Stop after this many seconds (default: until SIGINT or SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Config directory attached to the recording, with its map and laser mount (default: `configs/`).
    #[arg(long)]
    pub config_dir: Option<PathBuf>,
    /// Record this map_server YAML as the map instead of perception.toml's.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Attach no configs and no map (record the channels only).
    #[arg(long, conflicts_with_all = ["config_dir", "map"])]
    pub no_configs: bool,
}

/// Runs `robot record` on the channels under `prefix`.
pub fn record_command(prefix: &str, args: &RecordArgs) -> Result<()> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration must be a positive number of seconds, got {d}");
        }
    }
    let mut options = if args.no_configs {
        RecordOptions::default()
    } else {
        let dir = crate::binaries::configs_dir(args.config_dir.as_deref())?;
        RecordOptions::from_config_dir(&dir).with_context(|| format!("config directory {}", dir.display()))?
    };
    if let Some(map) = &args.map {
        options.set_map(map);
    }
    // The one SIGINT/SIGTERM flag every process uses (shared_types::stop_signal).
    shared_types::stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    let handle = super::start(prefix, &args.output, options).context("cannot start recording")?;
    eprintln!("robot: recording prefix `{prefix}` into {} (Ctrl-C stops)", args.output.display());
    let until = args.duration.map(|d| Instant::now() + Duration::from_secs_f64(d));
    while !shared_types::stop_signal::requested() && until.is_none_or(|t| Instant::now() < t) && handle.is_running() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let stats = handle.stop().context("recording failed")?;
    let topics: Vec<String> = stats.per_topic.iter().filter(|(_, &n)| n > 0).map(|(t, n)| format!("{t} {n}")).collect();
    println!("recorded {} messages in {:.1} s to {}: {}", stats.messages, stats.duration_s, stats.path.display(), topics.join(", "));
    Ok(())
}
