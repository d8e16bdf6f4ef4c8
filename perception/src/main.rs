//! The `perception` binary: lidar check, benchmarks, and (later) the per-scan process.

mod cli;

use clap::{Parser, Subcommand};

/// Perception: lidar driver, localisation and planning.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The perception process: lidar → localisation → planning, on iceoryx2.
    Run(cli::run::Args),
    /// Connect to a URG lidar, print its info and some scans.
    LidarDump(cli::lidar_dump::Args),
    /// Re-run the pipeline on a recording's scans and check the pose fixes come out as recorded.
    Replay(cli::replay::Args),
    /// Benchmarks that print JSON.
    #[command(subcommand)]
    Bench(Bench),
}

#[derive(Debug, Subcommand)]
enum Bench {
    /// Global localisation (no initial pose) on a CARMEN log with TRUEPOS.
    Global(cli::bench_global::Args),
    /// Localisation on a CARMEN log against a map.
    Localize(cli::bench_localize::Args),
    /// Planning on a map.
    Plan(cli::bench_plan::Args),
    /// Map building (SLAM) on a CARMEN log, scored against ground-truth relations.
    Slam(cli::bench_slam::Args),
}

fn main() -> std::process::ExitCode {
    // Default `info`, as rt-loop: the log says why there is no path and when the lidar streams.
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    let args: Args = shared_types::cli::parse();
    shared_types::channel::init_iceoryx_logging();
    let result = match args.command {
        Command::Run(a) => cli::run::run(a),
        Command::LidarDump(a) => cli::lidar_dump::run(a),
        Command::Replay(a) => cli::replay::run(a),
        Command::Bench(Bench::Global(a)) => cli::bench_global::run(a),
        Command::Bench(Bench::Localize(a)) => cli::bench_localize::run(a),
        Command::Bench(Bench::Plan(a)) => cli::bench_plan::run(a),
        Command::Bench(Bench::Slam(a)) => cli::bench_slam::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("perception: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn parse(line: &[&str]) -> Args {
        shared_types::cli::try_parse_from::<Args, _, _>(line.iter().copied()).unwrap()
    }

    #[test]
    fn every_subcommand_takes_negative_numbers_and_lists() {
        let Command::Bench(Bench::Localize(_)) = parse(&["p", "bench", "localize", "--log", "l.clf", "--laser", "-0.1,0,0", "--perturb", "-0.1,5"]).command else { panic!() };
        let Command::Bench(Bench::Plan(_)) = parse(&["p", "bench", "plan", "--map", "m.yaml", "--start", "-14.5,-24.5", "--goal", "-1,-2", "--inflate", "-0.1"]).command else { panic!() };
        let Command::LidarDump(a) = parse(&["p", "lidar-dump", "--device", "/dev/x", "--timeout-s", "-1"]).command else { panic!() };
        assert_eq!(a.timeout_s, -1.0, "parsed, so that lidar-dump refuses it with its own message");
        let Command::Run(a) = parse(&["p", "run", "--map", "m.yaml", "--config-dir", "c"]).command else { panic!() };
        assert_eq!(a.map.as_deref(), Some(std::path::Path::new("m.yaml")));
    }
}
