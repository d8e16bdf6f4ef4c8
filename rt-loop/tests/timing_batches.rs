//! rt-loop publishes every cycle's timing record (issue #16): whole batches of 100 while it
//! runs and, on the way out, the last partial batch, so a recording ends with the last cycle
//! that ran. Real `ipc` channels, the real loop with the null motor backend.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use shared_types::channels::TimingBatch;
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};

#[test]
fn the_last_partial_timing_batch_is_published_on_exit() {
    let prefix = format!("rt_timing_batches_{}", std::process::id());
    let config = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.clone(), motor: Some(MotorBackend::Null), realtime: false, require_rt: false };
    let done = AtomicBool::new(false);
    let (ready_tx, ready_rx) = mpsc::channel();
    let (lens, cycles) = std::thread::scope(|s| {
        // The recorder: subscribes first, then polls while the loop runs and until the relay has
        // sent its last batch (bounded).
        let recorder = s.spawn(|| {
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let timing = open::<ipc::Service, TimingBatch>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            ready_tx.send(()).unwrap();
            let (mut lens, mut cycles) = (Vec::new(), Vec::new());
            let deadline = Instant::now() + Duration::from_secs(30);
            while !(done.load(Ordering::Acquire) && lens.iter().sum::<u32>() >= 250) && Instant::now() < deadline {
                while let Some(batch) = timing.receive().unwrap() {
                    lens.push(batch.len);
                    cycles.extend(batch.valid_records().iter().map(|r| r.cycle));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            (lens, cycles)
        });
        ready_rx.recv().unwrap();
        let mut rt = RtLoop::configure(&opts).unwrap();
        rt.run(&AtomicBool::new(false), None, Some(250));
        rt.finish();
        done.store(true, Ordering::Release);
        recorder.join().unwrap()
    });
    assert_eq!(lens, [100, 100, 50], "two whole batches and the partial one");
    assert_eq!(cycles, (0..250).collect::<Vec<u64>>(), "every cycle once, in order");
}
