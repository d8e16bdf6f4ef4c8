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
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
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
