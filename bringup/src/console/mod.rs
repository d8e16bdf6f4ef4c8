//! `robot console` (and `robot run --console`): the operator console, a web page to watch and
//! command the robot from a tablet or laptop (thesis outlook: operation without ControlDesk).
//!
//! One HTTP server (axum on tokio) in the operator tool, never in rt-loop or the per-scan path.
//! The page is embedded in the binary (`bringup/console/`), so it works on a robot without
//! internet. `hub` owns the iceoryx2 ports; `server` serves the page, the commands and the
//! WebSocket; `auth` decides who may; `validate` checks commands; `frames` builds what is sent.

mod auth;
mod frames;
mod hub;
mod server;
mod validate;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use anyhow::{anyhow, Context, Result};
use perception::plan::PlanSettings;
use shared_types::config::{self, PerceptionConfig, RobotConfig};
use shared_types::map::load_map;
use shared_types::stop_signal;


/// Commands at once / per second, over all pages (`429` past that).
const COMMAND_BURST: u32 = 10;
const COMMANDS_PER_SECOND: f64 = 5.0;

/// Arguments of `robot console`.
#[derive(Debug, Clone, clap::Args)]
pub struct ConsoleArgs {
    /// Address to listen on. Any address that is not loopback (0.0.0.0 included) needs a token.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// File whose first line is the token; without it, a non-loopback console generates one and
    /// prints it once, as a URL.
    #[arg(long)]
    pub token_file: Option<PathBuf>,
    /// Directory with `robot.toml` and `perception.toml` (the map and the footprint); default
    /// the repository's `configs/`.
    #[arg(long)]
    pub config_dir: Option<PathBuf>,
    /// Started by `robot run`, whose stdout is its summary: the URL goes to stderr.
    #[arg(skip)]
    pub beside_run: bool,
}

/// A running console; dropping it stops the server and the hub.
pub struct Console {
    shared: Arc<hub::Shared>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Drop for Console {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(shutdown) = self.shutdown.take() {
            let _ = shutdown.send(());
        }
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

fn load_configs(dir: &Path) -> Result<(RobotConfig, PerceptionConfig, PathBuf)> {
    let robot_path = dir.join("robot.toml");
    let perception_path = dir.join("perception.toml");
    let robot: RobotConfig = config::load(&robot_path).context("bad robot config")?;
    let perception: PerceptionConfig = config::load(&perception_path).context("bad perception config")?;
    let map_yaml = perception.map_yaml(perception_path.parent().unwrap_or(Path::new(".")));
    Ok((robot, perception, map_yaml))
}

/// Starts a console for the system under `prefix` on its own threads and prints its URL.
pub fn start(prefix: &str, args: &ConsoleArgs) -> Result<Console> {
    let token = match &args.token_file {
        Some(path) => Some(auth::read_token_file(path).map_err(|e| anyhow!(e))?),
        None if args.listen.ip().is_loopback() => None,
        None => Some(auth::generate_token()),
    };
    let generated = token.is_some() && args.token_file.is_none();
    let access = auth::Access::new(args.listen, token.clone()).map_err(|e| anyhow!(e))?;
    let dir = crate::binaries::configs_dir(args.config_dir.as_deref())?;
    let (robot, perception, map_yaml) = load_configs(&dir)?;
    let (_, grid) = load_map(&map_yaml).context("the console's map")?;
    let settings = PlanSettings::new(&perception.planner, robot.geometry.track_m).map_err(|e| anyhow!("{}: {e}", dir.join("perception.toml").display()))?;
    let hello = frames::hello(&grid, &robot, prefix, access.token_required());
    let validator = validate::Validator::new(grid, settings, &robot).map_err(|e| anyhow!("{}: {e}", map_yaml.display()))?;

    let shared = hub::Shared::new();
    let (command_tx, command_rx) = std::sync::mpsc::channel();
    let hub_thread = hub::spawn(prefix, robot.laser.base_from_laser(), shared.clone(), command_rx)?;
    let app = Arc::new(server::App {
        access,
        shared: shared.clone(),
        hello: hello.into(),
        commands: command_tx,
        validator: Arc::new(Mutex::new(validator)),
        limit: Mutex::new(validate::RateLimit::new(COMMAND_BURST, COMMANDS_PER_SECOND)),
    });
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the console's runtime")?;
    let listener = runtime.block_on(tokio::net::TcpListener::bind(args.listen)).with_context(|| format!("cannot listen on {}", args.listen))?;
    let addr = listener.local_addr()?;
    let (shutdown, shutdown_rx) = tokio::sync::oneshot::channel::<()>();
    let http_thread = std::thread::Builder::new().name("console-http".into()).spawn(move || {
        let serve = axum::serve(listener, server::router(app)).with_graceful_shutdown(async {
            let _ = shutdown_rx.await;
        });
        if let Err(e) = runtime.block_on(async { serve.await }) {
            tracing::error!("console: the HTTP server failed: {e}");
        }
    })?;
    let mut lines = vec![format!("console: listening on http://{addr}/ (prefix `{prefix}`)")];
    if let (true, Some(token)) = (generated, &token) {
        let host = if addr.ip().is_unspecified() { format!("<this machine's address>:{}", addr.port()) } else { addr.to_string() };
        // Printed once, here only: whoever has this URL can drive the robot.
        lines.push(format!("console: open http://{host}/#token={token}"));
    }
    for line in lines {
        if args.beside_run {
            eprintln!("robot: {line}");
        } else {
            println!("{line}");
        }
    }
    Ok(Console { shared, shutdown: Some(shutdown), threads: vec![http_thread, hub_thread] })
}

/// `robot console`: serves until SIGINT/SIGTERM.
pub fn console_command(prefix: &str, args: &ConsoleArgs) -> Result<()> {
    stop_signal::install().context("cannot install SIGINT/SIGTERM handlers")?;
    let console = start(prefix, args)?;
    while !stop_signal::requested() {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    drop(console);
    Ok(())
}
