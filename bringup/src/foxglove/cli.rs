//! `robot foxglove [--listen ADDR]`: serves a running system to Foxglove until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

use super::{LiveOptions, DEFAULT_LISTEN};
use crate::record::RecordOptions;

/// Arguments of `robot foxglove`.
#[derive(Debug, Clone, clap::Args)]
pub struct FoxgloveArgs {
    /// Address to listen on (loopback only: the server cannot check a token; port 0 picks one).
    #[arg(long, default_value = DEFAULT_LISTEN)]
    pub listen: SocketAddr,
    /// Config directory with the map and laser mount (default: `configs/`).
    #[arg(long)]
    pub config_dir: Option<PathBuf>,
    /// Serve this map_server YAML as the map (and check client poses against it) instead of perception.toml's.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Client topic whose poses become goals (repeatable; default: /move_base_simple/goal and /goal_pose).
    #[arg(long = "goal-topic")]
    pub goal_topics: Vec<String>,
    /// Client topic whose poses become initial poses (repeatable; default: /initialpose).
    #[arg(long = "pose-topic")]
    pub pose_topics: Vec<String>,
}

impl FoxgloveArgs {
    /// The live options with `record` as the map and laser mount.
    pub fn options(&self, record: RecordOptions) -> LiveOptions {
        let mut options = LiveOptions::new(self.listen, record);
        if !self.goal_topics.is_empty() {
            options.goal_topics = self.goal_topics.clone();
        }
        if !self.pose_topics.is_empty() {
            options.pose_topics = self.pose_topics.clone();
        }
        options
    }
}

/// Runs `robot foxglove` on the channels under `prefix`.
pub fn foxglove_command(prefix: &str, args: &FoxgloveArgs) -> Result<()> {
    super::check_listen(args.listen)?;
    let dir = crate::binaries::configs_dir(args.config_dir.as_deref())?;
    let mut record = RecordOptions::from_config_dir(&dir).with_context(|| format!("config directory {}", dir.display()))?;
    if let Some(map) = &args.map {
        record.set_map(map);
    }
    shared_types::stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    let handle = super::start(prefix, args.options(record)).context("cannot start the Foxglove server")?;
    // The command's own output: where to point Foxglove (a test reads the port from it).
    println!("foxglove: ws://{}:{} (prefix `{prefix}`; Ctrl-C stops)", args.listen.ip(), handle.port());
    while !shared_types::stop_signal::requested() && handle.is_running() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = handle.stop().context("the Foxglove server failed")?;
    eprintln!("robot: foxglove server stopped; {sent} commands sent for clients");
    Ok(())
}
