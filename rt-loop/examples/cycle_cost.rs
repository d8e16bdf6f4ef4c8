//! Benchmark: the cost of one `read → update → write` cycle without the sleep (no real-time
//! setup, null motor, no peers, Waiting), and of the controller's update while following a full
//! 5002-point path, plus a plan switch (the nearest-point search over the whole path).
//! `cargo run --release -p rt-loop --example cycle_cost`

use hdrhistogram::Histogram;
use rt_loop::{Controller, Options, RtLoop};
use shared_types::channels::{Command, CommandKind, PathPoint, PoseFix, Safety, TimedPath, PATH_CAPACITY};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};
use shared_types::{Pose2, RunState, Stamp};

fn print(name: &str, hist: &Histogram<u64>) {
    let us = |q: f64| hist.value_at_quantile(q) as f64 / 1000.0;
    println!("{name}: p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.2} µs over {}",
        us(0.5), us(0.99), us(0.999), hist.max() as f64 / 1000.0, hist.len());
}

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
            // Let the relay thread drain the rings now and then.
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    rt.finish();
    print("whole cycle, Waiting (no sleep)", &hist);

    // The update alone while Following a full-length path (simulated time).
    let mut c = Controller::new(&opts.config, &opts.robot, Pose2::default());
    let mut path = Box::new(TimedPath::EMPTY);
    path.plan_id = 1;
    path.len = PATH_CAPACITY as u32;
    for i in 0..PATH_CAPACITY {
        path.points[i] = PathPoint { x: 0.01 * i as f64, y: 0.0, t: 0.5 * i as f64 };
    }
    let mut now = Stamp::from_secs_f64(100.0);
    c.path(now, &path);
    let heartbeat = |now| Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, ..Default::default() };
    c.safety(now, &heartbeat(now));
    c.command(now, &Command { kind: CommandKind::Start as u32, ..Default::default() });
    let mut update = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3)?;
    for k in 0..100_000 {
        now = now.add_nanos(1_000_000);
        if k % 100 == 0 {
            c.safety(now, &heartbeat(now));
        }
        if k % 500 == 499 {
            let scan_stamp = now.add_secs_f64(-0.3);
            let pose_in_map = c.model_pose_at(scan_stamp).unwrap_or_default();
            c.pose_fix(now, &PoseFix { scan_stamp, publish_stamp: now, pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, ..Default::default() });
        }
        let t = Stamp::now();
        c.step(now, 0.001);
        update.saturating_record(Stamp::now().nanos_since(t).max(1));
    }
    anyhow::ensure!(c.state() == RunState::Following, "not following: {:?}", c.state());
    print("controller update, Following", &update);
    let mut switch = Histogram::<u64>::new_with_bounds(1, 1_000_000_000, 3)?;
    for id in 2..1000 {
        path.plan_id = id;
        let t = Stamp::now();
        c.path(now, &path);
        switch.saturating_record(Stamp::now().nanos_since(t).max(1));
    }
    print("plan switch (5002-point copy + nearest point)", &switch);
    Ok(())
}
