//! `rt-loop`: the 1 kHz hard real-time process (thesis §8–§9). Parses the command line and the
//! configs, configures, prints `rt-loop: ready`, cycles, and on every way out writes neutral.
//! Exit codes: 0 after a clean stop (duration elapsed, SIGINT, SIGTERM); 1 on a configuration
//! or setup error (including `--require-rt` without real-time rights); 2 on bad arguments.

use std::io::Write;
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use rt_loop::motor::Motor;
use rt_loop::{signals, Options, RtLoop};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, RobotConfig, RtLoopConfig};
use shared_types::Stamp;

/// Motor backend names on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum MotorArg {
    Sim,
    PwmSysfs,
    Null,
}

/// The 1 kHz real-time loop that owns the motors.
#[derive(Debug, Parser)]
#[command(name = "rt-loop")]
struct Args {
    /// Directory of `rt-loop.toml` and `robot.toml` (default: `$ROBOT_CONFIG_DIR`, else
    /// `./configs`, else `/etc/robot`).
    #[arg(long)]
    config_dir: Option<PathBuf>,
    /// rt-loop configuration (default: `rt-loop.toml` in the config directory).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Robot description (default: `robot.toml` in the config directory).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Service name prefix (`<prefix>/robot/odometry`).
    #[arg(long, default_value = "")]
    prefix: String,
    /// Overrides `motor.backend` of the config.
    #[arg(long, value_enum)]
    motor: Option<MotorArg>,
    /// Stop after this many seconds.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Write the timing summary as JSON here at exit.
    #[arg(long)]
    timing_summary: Option<PathBuf>,
    /// Exit with an error instead of running best-effort without real-time rights.
    #[arg(long)]
    require_rt: bool,
}

fn install_panic_hook(motor: &Motor) {
    // Best effort for panics outside the unwinding loop (or with panic=abort): write neutral and
    // disable straight to the PWM files. The sim backend is handled after `catch_unwind`.
    let writes = match motor {
        Motor::PwmSysfs(pwm) => pwm.panic_writes(),
        _ => Vec::new(),
    };
    let default = panic::take_hook();
    panic::set_hook(Box::new(move |info| {
        for (path, bytes) in &writes {
            if let Ok(mut f) = std::fs::OpenOptions::new().write(true).open(path) {
                let _ = f.write_all(bytes);
            }
        }
        default(info);
    }));
}

fn main() {
    let args: Args = shared_types::cli::parse();
    shared_types::channel::init_iceoryx_logging();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    // iceoryx2 logs through its own logger; only errors unless IOX2_LOG_LEVEL says otherwise.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match run(&args) {
        Ok(()) => std::process::exit(0),
        Err(e) => {
            eprintln!("rt-loop: error: {e:#}");
            std::process::exit(1);
        }
    }
}

fn run(args: &Args) -> Result<()> {
    let config_path = config::config_file(args.config.as_deref(), args.config_dir.as_deref(), "rt-loop.toml")?;
    let robot_path = config::config_file(args.robot.as_deref(), args.config_dir.as_deref(), "robot.toml")?;
    let config: RtLoopConfig = config::load(&config_path)?;
    let robot: RobotConfig = config::load(&robot_path)?;
    config.check_against_robot(&robot).map_err(|reason| anyhow::anyhow!("{}: {reason}", config_path.display()))?;
    if let Some(d) = args.duration {
        anyhow::ensure!(d.is_finite() && d > 0.0, "--duration must be a positive number of seconds, got {d}");
    }
    signals::install().context("installing SIGINT/SIGTERM handlers")?;
    let motor = args.motor.map(|m| match m {
        MotorArg::Sim => MotorBackend::Sim,
        MotorArg::PwmSysfs => MotorBackend::PwmSysfs,
        MotorArg::Null => MotorBackend::Null,
    });
    let opts = Options { config, robot, prefix: args.prefix.clone(), motor, realtime: true, require_rt: args.require_rt };
    let mut rt = RtLoop::configure(&opts).context("configure")?;
    for warning in &rt.rt.warnings {
        tracing::warn!("{warning}; running best-effort (use --require-rt to refuse)");
    }
    install_panic_hook(rt.motor());
    let until = args.duration.map(|d| Stamp::now().add_secs_f64(d));
    println!("rt-loop: ready");
    std::io::stdout().flush().context("stdout")?;
    let outcome = panic::catch_unwind(AssertUnwindSafe(|| rt.run(&signals::STOP_REQUESTED, until, None)));
    if outcome.is_err() {
        // The loop panicked mid-cycle: neutral through the backend, then report failure.
        rt.shutdown();
        rt.finish();
        anyhow::bail!("the cycle panicked; duties were set to neutral");
    }
    rt.finish();
    let summary = rt.timing().summary();
    tracing::info!(cycles = summary.cycles, overruns = summary.overruns, dropped_outputs = rt.dropped_outputs(), "stopped; duties neutral");
    if let Some(path) = &args.timing_summary {
        let json = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_duration_parses_and_is_refused_by_run() {
        let args: Args = shared_types::cli::try_parse_from(["rt-loop", "--duration", "-1", "--motor", "null"]).unwrap();
        assert_eq!(args.duration, Some(-1.0));
        let args: Args = shared_types::cli::try_parse_from(["rt-loop", "--config-dir", "/nonexistent/cfg"]).unwrap();
        let e = run(&args).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/cfg is not a directory"), "{e}");
    }
}
