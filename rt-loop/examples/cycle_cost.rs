//! Benchmark: the cost of one `read → update → write` cycle without the sleep (no real-time
//! setup, null motor, live channels with no peers), printed as percentiles.
//! `cargo run --release -p rt-loop --example cycle_cost`

use hdrhistogram::Histogram;
use rt_loop::{Options, RtLoop};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};
use shared_types::Stamp;

fn main() -> anyhow::Result<()> {
    let opts = Options {
        config: config::load(&repo_configs_dir().join("rt-loop.toml"))?,
        robot: config::load(&repo_configs_dir().join("robot.toml"))?,
        prefix: format!("rt_cycle_cost_{}", std::process::id()),
        motor: Some(MotorBackend::Null),
        realtime: false,
        require_rt: false,
    };
    let mut rt = RtLoop::configure(&opts)?;
    let mut hist = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3)?;
    for _ in 0..200_000 {
        let wake = Stamp::now();
        rt.cycle(wake, wake);
        hist.saturating_record(Stamp::now().nanos_since(wake).max(1));
        if hist.len() % 1000 == 0 {
            // Let the publishing thread drain the rings now and then.
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    rt.finish();
    let us = |q: f64| hist.value_at_quantile(q) as f64 / 1000.0;
    println!("cycle (no sleep): p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.2} µs over {} cycles",
        us(0.5), us(0.99), us(0.999), hist.max() as f64 / 1000.0, hist.len());
    Ok(())
}
