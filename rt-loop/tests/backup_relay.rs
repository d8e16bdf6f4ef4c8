//! The backup relay (issue #17, `[realtime] backup_relay_core`, `rt-loop/src/relay_backup.rs`):
//! with both relays taking every pose fix and verdict, the cycle uses each exactly once (a
//! P-correction applied twice would move the model twice as far); with the main relay leaving
//! them to the backup (`RT_LOOP_BACKUP_ONLY=1`, as if its core were not scheduled at all), the
//! backup alone still delivers every one, woken by perception's notifications. Real `ipc`
//! channels, a perception stand-in on its own thread and the real loop (null motor backend, no
//! real-time setup: the pin and priority are `signals.rs`'s).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::prelude::*;
use rt_loop::relay_trace::{TraceRecord, TracedInput, Via};
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use shared_types::channels::{rt_wake, PoseFix, Safety};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir, RtLoopConfig};
use shared_types::{Pose2, Stamp};

const FIXES: u64 = 20;

fn rt_loop(prefix: &str) -> RtLoop {
    let mut config: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    // Any core but the main relay's (0 shipped); without the real-time setup it is not pinned.
    config.realtime.backup_relay_core = Some(1);
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.to_string(), motor: Some(MotorBackend::Null), realtime: false, require_rt: false };
    RtLoop::configure(&opts).unwrap()
}

/// Perception's part: a fix and a verdict every 20 ms, each followed by its notification, as
/// `perception/src/cli/run_outputs.rs` sends them; then a little time for the last copies.
fn perception(prefix: &str, stop: &AtomicBool) {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let fix = open::<ipc::Service, PoseFix>(&node, prefix).unwrap().publisher_builder().create().unwrap();
    let safety = open::<ipc::Service, Safety>(&node, prefix).unwrap().publisher_builder().create().unwrap();
    let wake = rt_wake::open(&node, prefix).unwrap().notifier_builder().create().unwrap();
    // Let both relays connect to the new publishers, and the model's history fill.
    std::thread::sleep(Duration::from_millis(300));
    for seq in 1..=FIXES {
        let now = Stamp::now();
        // A scan 50 ms ago, 1 mm from the standing model: a small P-correction each.
        let scan_stamp = Stamp::from_nanos(now.nanos - 50_000_000);
        let pose_in_map = Pose2::new(0.001, 0.0, 0.0);
        fix.send_copy(PoseFix { scan_stamp, publish_stamp: Stamp::now(), pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, seq, ..Default::default() }).unwrap();
        wake.notify().unwrap();
        safety.send_copy(Safety { scan_stamp, publish_stamp: Stamp::now(), nearest_m: 1.0, seq, ..Default::default() }).unwrap();
        wake.notify().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Release);
}

/// Runs the loop against [`perception`]; returns the merge's counts, the fixes the controller
/// applied and the relays' trace.
fn run(prefix: &str) -> ([rt_loop::relay_merge::Merge; 2], u64, Vec<TraceRecord>) {
    let mut rt = rt_loop(prefix);
    let mut trace = rt.take_relay_trace().unwrap();
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| perception(prefix, &stop));
        // Bounded: the peer ends the run, 30 s at the latest.
        rt.run(&stop, Some(Stamp::now().add_secs_f64(30.0)), None);
    });
    rt.finish();
    let mut records = Vec::new();
    while let Some(r) = trace.pop() {
        records.push(r);
    }
    (rt.relay_merge().expect("the backup relay runs"), rt.controller().counters().pose_fixes_applied, records)
}

fn fixes_taken_by(records: &[TraceRecord], backup: bool) -> usize {
    records.iter().filter(|r| r.input == TracedInput::PoseFix && (r.via == Via::Backup) == backup).count()
}

#[test]
fn each_fix_is_used_once_from_two_relays_and_the_backup_alone_delivers_them_all() {
    // Both relays take every fix and verdict.
    let (merge, applied, records) = run(&format!("rt_backup_both_{}", std::process::id()));
    let [fix, safety] = merge;
    assert_eq!(fixes_taken_by(&records, true), FIXES as usize, "the backup took every fix: {records:?}");
    assert_eq!(fixes_taken_by(&records, false), FIXES as usize, "the main relay took every fix: {records:?}");
    assert_eq!(applied, FIXES, "each fix applied exactly once: {fix:?}");
    assert_eq!(fix.used[0] + fix.used[1], FIXES, "{fix:?}");
    assert_eq!(fix.dropped, FIXES, "every second copy dropped: {fix:?}");
    // The verdicts too (the loop's own start-up may add none: no other publisher).
    assert_eq!((safety.used[0] + safety.used[1], safety.dropped), (FIXES, FIXES), "{safety:?}");

    // The main relay leaves fixes and verdicts to the backup: it alone delivers every one.
    // SAFETY of the environment: this test is the only one in its binary, and the variable is
    // read by `configure` only.
    std::env::set_var("RT_LOOP_BACKUP_ONLY", "1");
    let (merge, applied, records) = run(&format!("rt_backup_only_{}", std::process::id()));
    std::env::remove_var("RT_LOOP_BACKUP_ONLY");
    let [fix, safety] = merge;
    assert_eq!(fixes_taken_by(&records, false), 0, "the main relay took a fix: {records:?}");
    assert_eq!(applied, FIXES, "every fix applied, once: {fix:?}");
    assert_eq!((fix.used, fix.dropped), ([0, FIXES], 0), "all from the backup's ring");
    assert_eq!((safety.used, safety.dropped), ([0, FIXES], 0), "all verdicts from the backup's ring");
    // Taken on the notification (the backup has no tick): each within a period of its publish
    // would be a timing assertion, so only the order is checked.
    assert!(records.iter().all(|r| r.pushed >= r.publish), "pushed before it was published: {records:?}");
}
