//! rt-loop publishes every cycle's timing record (issue #16): whole batches of 100 while it
//! runs and, on the way out, the last partial batch, so a recording ends with the last cycle
//! that ran; with the wake spin on too. Real `ipc` channels, the real loop with the null motor
//! backend.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use rt_loop::timing::Summary;
use shared_types::channels::{CycleRecord, TimingBatch};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir, RtLoopConfig};

/// Runs `n` cycles of the real loop with `[realtime] wake_spin_us` = `spin_us` while a recorder
/// subscribes to `robot/timing`; returns the batches' lengths, their records and the summary.
fn run_and_record(tag: &str, spin_us: u64, n: u64) -> (Vec<u32>, Vec<CycleRecord>, Summary) {
    let prefix = format!("rt_timing_batches_{tag}_{}", std::process::id());
    let mut config: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    config.realtime.wake_spin_us = spin_us;
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.clone(), motor: Some(MotorBackend::Null), realtime: false, require_rt: false };
    let done = AtomicBool::new(false);
    let (ready_tx, ready_rx) = mpsc::channel();
    std::thread::scope(|s| {
        // The recorder: subscribes first, then polls while the loop runs and until the relay has
        // sent its last batch (bounded).
        let recorder = s.spawn(|| {
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let timing = open::<ipc::Service, TimingBatch>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            ready_tx.send(()).unwrap();
            let (mut lens, mut records) = (Vec::new(), Vec::new());
            let deadline = Instant::now() + Duration::from_secs(30);
            while !(done.load(Ordering::Acquire) && lens.iter().sum::<u32>() as u64 >= n) && Instant::now() < deadline {
                while let Some(batch) = timing.receive().unwrap() {
                    lens.push(batch.len);
                    records.extend_from_slice(batch.valid_records());
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            (lens, records)
        });
        ready_rx.recv().unwrap();
        let mut rt = RtLoop::configure(&opts).unwrap();
        rt.run(&AtomicBool::new(false), None, Some(n));
        rt.finish();
        done.store(true, Ordering::Release);
        let (lens, records) = recorder.join().unwrap();
        (lens, records, rt.timing().summary())
    })
}

#[test]
fn the_last_partial_timing_batch_is_published_on_exit() {
    let (lens, records, _) = run_and_record("partial", 0, 250);
    assert_eq!(lens, [100, 100, 50], "two whole batches and the partial one");
    assert_eq!(records.iter().map(|r| r.cycle).collect::<Vec<u64>>(), (0..250).collect::<Vec<u64>>(), "every cycle once, in order");
}

/// The wake spin (issue #17): the cycle sleeps to 150 µs before each deadline and spins the rest.
/// It still runs every cycle and records it, never starts one before its deadline (the spin ends
/// there, not at the timer), stays on the 1 ms grid, and the summary has the timer's own wakes.
#[test]
fn with_the_wake_spin_every_cycle_runs_on_its_grid_never_before_its_deadline() {
    let (lens, records, summary) = run_and_record("spin", 150, 300);
    assert_eq!(lens.iter().sum::<u32>(), 300, "{lens:?}");
    assert_eq!(records.iter().map(|r| r.cycle).collect::<Vec<u64>>(), (0..300).collect::<Vec<u64>>());
    for r in &records {
        assert!(r.wake >= r.deadline, "cycle {} woke {} ns before its deadline", r.cycle, r.deadline.nanos - r.wake.nanos);
        assert_eq!(r.deadline.nanos_since(records[0].deadline) % 1_000_000, 0, "cycle {} off the grid", r.cycle);
    }
    assert_eq!(summary.cycles, 300, "{summary:?}");
    assert!(summary.timer_wake_p50_us > 0.0 && summary.timer_past_deadline <= 300, "{summary:?}");
}
