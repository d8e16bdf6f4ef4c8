//! The relay's scan poll (issue #17, `rt-loop/src/relay_poll.rs`): after perception's
//! "scan started" event the relay polls for that scan's pose fix and verdict, so they reach the
//! cycle without a notification of their own; and a perception that goes silent after the event
//! holds the relay only until the cap, after which the event path takes inputs again. Real `ipc`
//! channels and the real loop (null motor backend, no real-time setup).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::prelude::*;
use rt_loop::relay_trace::{TracedInput, Via};
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use shared_types::channels::{rt_wake, PoseFix, Safety};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};
use shared_types::Stamp;

/// A CPU that is never the relay's: the event says perception runs elsewhere, so it polls.
const OTHER_CPU: Option<usize> = Some(200);

fn rt_loop(prefix: &str) -> RtLoop {
    let config = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.to_string(), motor: Some(MotorBackend::Null), realtime: false, require_rt: false };
    RtLoop::configure(&opts).unwrap()
}

#[test]
fn a_scans_fix_and_verdict_are_taken_by_the_scan_poll_and_a_silent_perception_is_capped() {
    let prefix = format!("rt_scan_poll_{}", std::process::id());
    let mut rt = rt_loop(&prefix);
    let mut trace = rt.take_relay_trace().unwrap();
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| {
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let fix = open::<ipc::Service, PoseFix>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
            let safety = open::<ipc::Service, Safety>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
            let wake = rt_wake::open(&node, &prefix).unwrap().notifier_builder().create().unwrap();
            // Let the relay connect to the new publishers (its tick does, every period).
            std::thread::sleep(Duration::from_millis(200));
            for seq in 1..=10u64 {
                // As perception: the event, the scan's work, then the fix and the verdict, here
                // without their notifications, so only the scan poll (or a tick) takes them.
                wake.notify_with_custom_event_id(rt_wake::scan_started(OTHER_CPU)).unwrap();
                std::thread::sleep(Duration::from_micros(1500));
                fix.send_copy(PoseFix { publish_stamp: Stamp::now(), seq, rms_m: 0.01, inlier_ratio: 0.9, ..Default::default() }).unwrap();
                safety.send_copy(Safety { publish_stamp: Stamp::now(), seq, nearest_m: 1.0, ..Default::default() }).unwrap();
                std::thread::sleep(Duration::from_millis(40));
            }
            // Silent after the event: no verdict comes. Well past the cap, a fix with its
            // notification must be taken by the event wake: the relay left the poll.
            wake.notify_with_custom_event_id(rt_wake::scan_started(OTHER_CPU)).unwrap();
            std::thread::sleep(Duration::from_millis(60));
            fix.send_copy(PoseFix { publish_stamp: Stamp::now(), seq: 100, rms_m: 0.01, inlier_ratio: 0.9, ..Default::default() }).unwrap();
            wake.notify().unwrap();
            std::thread::sleep(Duration::from_millis(50));
            stop.store(true, Ordering::Release);
        });
        // Bounded: the peer ends the run, 30 s at the latest.
        rt.run(&stop, Some(Stamp::now().add_secs_f64(30.0)), None);
    });
    rt.finish();
    let mut records = Vec::new();
    while let Some(r) = trace.pop() {
        records.push(r);
    }
    let scan_fixes: Vec<_> = records.iter().filter(|r| r.input == TracedInput::PoseFix && r.seq <= 10).collect();
    let verdicts: Vec<_> = records.iter().filter(|r| r.input == TracedInput::Safety).collect();
    assert_eq!(scan_fixes.len(), 10, "every fix reached the relay: {records:?}");
    assert_eq!(verdicts.len(), 10, "every verdict reached the relay: {records:?}");
    // Polled, not woken: a poll that began before the sample was published took it. Not all of
    // them: unpinned and without SCHED_FIFO here, the relay's wake on the event may come after
    // the fix on a loaded machine (then its tick takes it).
    for (name, set) in [("fixes", &scan_fixes), ("verdicts", &verdicts)] {
        let polled: Vec<_> = set.iter().filter(|r| r.via == Via::Scan).collect();
        assert!(!polled.is_empty(), "no {name} taken by the scan poll: {set:?}");
        assert!(polled.iter().all(|r| r.pass_start < r.publish), "a scan poll began after what it took: {polled:?}");
    }
    let late = records.iter().find(|r| r.input == TracedInput::PoseFix && r.seq == 100).expect("the fix after the silent scan");
    assert_ne!(late.via, Via::Scan, "the poll for the silent scan did not end at its cap: {late:?}");
}
