//! `robot`: the operator tool. Launches and supervises the processes on the simulator
//! (`robot run`), and talks to a running system (on the robot as in the simulator).

mod binaries;
mod children;
mod foxglove;
mod console;
mod link;
mod map_build;
mod map_record;
mod monitor;
mod prefix;
mod record;
mod run;
mod setup;
mod soak;
mod summary;
mod teleop;
mod teleop_script;
mod trace;

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use shared_types::channels::CommandKind;
use shared_types::{Pose2, RunState};

/// The operator tool.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Run prefix of the channel names (the `--prefix` the processes were started with).
    #[arg(long, global = true, default_value = "")]
    prefix: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Start sim, perception and rt-loop and drive a scenario to its goal.
    Run(run::RunArgs),
    /// N simulator runs of generated scenarios (lab and depot, boxes, moving obstacles, lidar
    /// faults), a line per run and a summary; failed runs keep scenario and recording.
    Soak(soak::SoakArgs),
    /// Start (or resume) driving.
    Start,
    /// Stop: duties neutral until the next start.
    Stop,
    /// Leave the fault state.
    Reset,
    /// Send a new goal (m, m, rad).
    Goal { x: f64, y: f64, theta: f64 },
    /// Send the approximate initial pose (m, m, rad).
    Pose { x: f64, y: f64, theta: f64 },
    /// Drive by hand: keyboard in a terminal, or `--script FILE` (lines `t v w`).
    Teleop(teleop::TeleopArgs),
    /// Print the running system's state.
    Status {
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
    /// Record every channel under `--prefix` into an MCAP file.
    Record(record::RecordArgs),
    /// Serve every channel under `--prefix` live to Foxglove (ws://127.0.0.1:8765); goals and
    /// initial poses published from its 3D panel become commands.
    Foxglove(foxglove::FoxgloveArgs),
    /// Serve the operator console (a web page to watch and command the robot).
    Console(console::ConsoleArgs),
    /// Maps: record a drive in mapping mode, build a map from a drive's log.
    Map {
        #[command(subcommand)]
        command: map_build::MapCommand,
    },
    /// Reports on recorded timing traces.
    Trace {
        #[command(subcommand)]
        command: trace::TraceCommand,
    },
}

fn send(prefix: &str, kind: CommandKind, pose: Pose2) -> Result<()> {
    let mut link = link::Link::open(prefix)?;
    link.send(kind, pose)?;
    // Stay until rt-loop has seen it (the status shows it) so the sample is not dropped with
    // our process, or give up after a second and say so.
    let deadline = Instant::now() + Duration::from_secs(1);
    while Instant::now() < deadline {
        if let Some(status) = link::latest(&link.status)? {
            if status.stamp.nanos > shared_types::Stamp::now().nanos.saturating_sub(50_000_000) {
                println!("sent; rt-loop state {}", RunState::from_u8(status.run_state).map(RunState::name).unwrap_or("?"));
                return Ok(());
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    println!("sent; no rt-loop status seen on prefix `{prefix}` (is it running?)");
    Ok(())
}

fn status(prefix: &str, json: bool) -> Result<()> {
    let link = link::Link::open(prefix)?;
    let deadline = Instant::now() + Duration::from_secs(1);
    let status = loop {
        if let Some(s) = link::latest(&link.status)? {
            break s;
        }
        if Instant::now() > deadline {
            anyhow::bail!("no rt-loop status on prefix `{prefix}` within 1 s (is rt-loop running?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let state = RunState::from_u8(status.run_state).map(RunState::name).unwrap_or("?");
    // Perception's word on localisation (robot/safety beats every 50 ms): LOST, ambiguous, …
    let deadline = Instant::now() + Duration::from_millis(300);
    let safety = loop {
        if let Some(s) = link::latest(&link.safety)? {
            break Some(s);
        }
        if Instant::now() > deadline {
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let localisation = safety.map_or("unknown (no perception heartbeat)", |s| localisation_text(s.flags));
    if json {
        let value = serde_json::json!({
            "state": state, "reason": status.reason, "reason_name": setup::reason_name(status.reason),
            "localisation": localisation,
            "lost": safety.is_some_and(|s| s.flags & shared_types::channels::safety::flags::LOST != 0),
            "ambiguous": safety.is_some_and(|s| s.flags & shared_types::channels::safety::flags::AMBIGUOUS != 0),
            "pose": [status.pose_in_map.x, status.pose_in_map.y, status.pose_in_map.theta],
            "goal": status.has_goal.then_some([status.goal.x, status.goal.y, status.goal.theta]),
            "duty_left": status.duty_left, "duty_right": status.duty_right,
            "plan_id": status.plan_id, "cycles": status.cycles, "overruns": status.overruns,
            "rejected_inputs": status.rejected_inputs, "stops": status.stops,
        });
        println!("{value}");
    } else {
        println!(
            "state {state} (reason {}), localisation {localisation}, pose ({:.3}, {:.3}, {:.1}°), duties {:.3}/{:.3}, plan {}, cycles {}, overruns {}",
            setup::reason_name(status.reason),
            status.pose_in_map.x,
            status.pose_in_map.y,
            status.pose_in_map.theta.to_degrees(),
            status.duty_left,
            status.duty_right,
            status.plan_id,
            status.cycles,
            status.overruns
        );
    }
    Ok(())
}

/// What perception's `robot/safety` flags say about localisation, in words (issue 13).
fn localisation_text(f: u32) -> &'static str {
    use shared_types::channels::safety::flags;
    if f & flags::LOST != 0 {
        "LOST (relocalising)"
    } else if f & flags::AMBIGUOUS != 0 {
        "ambiguous (another place fits as well: give `robot pose` or turn the robot)"
    } else if f & flags::LOCALIZED != 0 {
        "localised"
    } else {
        "not localised (searching)"
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
    let args: Args = shared_types::cli::parse();
    shared_types::channel::init_iceoryx_logging();
    let none = Pose2::default();
    let result = match args.command {
        Command::Run(run_args) => {
            let json = run_args.json;
            match run::run(run_args).context("robot run") {
                Ok(summary) => {
                    if json {
                        println!("{}", serde_json::to_string_pretty(&summary).unwrap_or_default());
                    } else {
                        summary.print_text();
                    }
                    return if summary.success { ExitCode::SUCCESS } else { ExitCode::FAILURE };
                }
                Err(e) => Err(e),
            }
        }
        Command::Soak(soak_args) => match soak::soak(&soak_args).context("robot soak") {
            Ok(all_passed) => return if all_passed { ExitCode::SUCCESS } else { ExitCode::FAILURE },
            Err(e) => Err(e),
        },
        Command::Start => send(&args.prefix, CommandKind::Start, none),
        Command::Stop => send(&args.prefix, CommandKind::Stop, none),
        Command::Reset => send(&args.prefix, CommandKind::Reset, none),
        Command::Goal { x, y, theta } => send(&args.prefix, CommandKind::SetGoal, Pose2::new(x, y, theta)),
        Command::Pose { x, y, theta } => send(&args.prefix, CommandKind::SetInitialPose, Pose2::new(x, y, theta)),
        Command::Status { json } => status(&args.prefix, json),
        Command::Teleop(teleop_args) => teleop::teleop_command(&args.prefix, &teleop_args),
        Command::Record(record_args) => record::record_command(&args.prefix, &record_args),
        Command::Foxglove(fox_args) => foxglove::foxglove_command(&args.prefix, &fox_args),
        Command::Trace { command } => trace::trace_command(&command),
        Command::Console(console_args) => console::console_command(&args.prefix, &console_args),
        Command::Map { command } => map_build::map_command(&args.prefix, &command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("robot: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn parse(line: &[&str]) -> Result<Args, clap::Error> {
        shared_types::cli::try_parse_from::<Args, _, _>(line.iter().copied())
    }

    #[test]
    fn status_names_lost_before_ambiguous_before_localised() {
        use shared_types::channels::safety::flags;
        assert!(localisation_text(flags::LOST | flags::AMBIGUOUS | flags::LOCALIZED).starts_with("LOST"));
        assert!(localisation_text(flags::AMBIGUOUS).starts_with("ambiguous"));
        assert_eq!(localisation_text(flags::LOCALIZED | flags::LIDAR_OK), "localised");
        assert!(localisation_text(flags::LIDAR_OK).starts_with("not localised"));
    }

    #[test]
    fn goal_and_pose_take_negative_numbers() {
        let Command::Goal { x, y, theta } = parse(&["robot", "goal", "1", "-0.5", "0"]).unwrap().command else { panic!("not goal") };
        assert_eq!((x, y, theta), (1.0, -0.5, 0.0));
        let Command::Pose { x, y, theta } = parse(&["robot", "--prefix", "p", "pose", "-14.5", "-24.5", "-1.25"]).unwrap().command else { panic!("not pose") };
        assert_eq!((x, y, theta), (-14.5, -24.5, -1.25));
        assert!(parse(&["robot", "goal", "1", "-x", "0"]).is_err(), "a flag is still not a number");
    }

    #[test]
    fn run_never_uses_the_bare_service_names() {
        // The global `--prefix` (default "") reaches `robot run`'s own field: never the bare
        // names two runs would share.
        let Command::Run(run) = parse(&["robot", "run"]).unwrap().command else { panic!("not run") };
        assert!(run::run_prefix(&run).starts_with(&format!("run-{}-", std::process::id())), "{:?}", run.prefix);
        let Command::Run(run) = parse(&["robot", "--prefix", "p", "run"]).unwrap().command else { panic!("not run") };
        assert_eq!(run::run_prefix(&run), "p");
        let Command::Run(run) = parse(&["robot", "run", "--prefix", "q"]).unwrap().command else { panic!("not run") };
        assert_eq!(run::run_prefix(&run), "q");
    }

    #[test]
    fn run_takes_negative_numbers_and_the_last_config_dir() {
        let Command::Run(run) = parse(&["robot", "run", "--timeout", "-1", "--position-tolerance", "-0.01", "--config-dir", "a", "--config-dir", "b"]).unwrap().command else {
            panic!("not run")
        };
        // Parsed, so that the launcher can refuse them with its own message.
        assert_eq!((run.timeout, run.position_tolerance), (-1.0, -0.01));
        assert_eq!(run.config_dir.as_deref(), Some(std::path::Path::new("b")));
        let Command::Trace { .. } = parse(&["robot", "trace", "report", "x.mcap", "--stale-fix-s", "-1"]).unwrap().command else { panic!("not trace") };
    }
}
