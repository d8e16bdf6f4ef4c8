//! design.md "Real-time rules": after `configure` the cycle allocates nothing. A counting global
//! allocator counts allocations made on the loop's thread while it runs 10,500 cycles with live
//! iceoryx2 channels (`ipc::Service`): commands, two plans, pose fixes, heartbeats and encoder
//! counts coming in (fixes and verdicts notified on `robot/rt_wake`, and taken by the backup
//! relay too, so the cycle merges two rings), odometry, status, timing and sim/motor going out, read by another thread.
//! The first allocation, if any, is printed with its backtrace.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Barrier};
use std::time::Duration;

use iceoryx2::prelude::*;
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use shared_types::channels::{Command, CommandKind, EncoderCounts, MotorDuties, Odometry, PathPoint, PoseFix, Safety, Status, TimedPath, TimingBatch};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};
use shared_types::{Pose2, Stamp};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        // The first one is shown with its backtrace (captured with counting off) to find it.
        if ALLOCATIONS.fetch_add(1, Ordering::SeqCst) == 0 {
            COUNTING.with(|c| c.set(false));
            eprintln!("first allocation in the cycle: {}", std::backtrace::Backtrace::force_capture());
            COUNTING.with(|c| c.set(true));
        }
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn straight_path(plan_id: u64, from: f64) -> Box<TimedPath> {
    let mut p = Box::new(TimedPath::EMPTY);
    p.plan_id = plan_id;
    p.len = 300;
    for i in 0..300 {
        p.points[i] = PathPoint { x: from + 0.01 * i as f64, y: 0.0, t: 0.5 * i as f64 };
    }
    p.goal = Pose2::new(from + 2.99, 0.0, 0.0);
    p
}

/// Perception and operator stand-in: publishes on every input channel until `stop`.
fn traffic(prefix: String, ready: Arc<Barrier>, stop: Arc<AtomicBool>) {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let command = open::<ipc::Service, Command>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    let path = open::<ipc::Service, TimedPath>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    let fix = open::<ipc::Service, PoseFix>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    let safety = open::<ipc::Service, Safety>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    let encoder = open::<ipc::Service, EncoderCounts>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    // As perception: a notification after each fix and verdict (the backup relay's only wake).
    let wake = shared_types::channels::rt_wake::open(&node, &prefix).unwrap().notifier_builder().create().unwrap();
    ready.wait();
    let cmd = |kind: CommandKind, seq| Command::new(kind, Pose2::default(), seq);
    path.send_copy(*straight_path(1, 0.0)).unwrap();
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(1));
        k += 1;
        let now = Stamp::now();
        encoder.send_copy(EncoderCounts { stamp: now, left_pulses: k as i64, right_pulses: k as i64 }).unwrap();
        if k % 100 == 1 {
            safety.send_copy(Safety { scan_stamp: now, publish_stamp: now, nearest_m: 1.0, seq: k, ..Default::default() }).unwrap();
            wake.notify().unwrap();
        }
        if k.is_multiple_of(300) {
            let pose_in_map = Pose2::new(0.001 * (k % 7) as f64, 0.0, 0.0);
            let scan_stamp = Stamp::from_nanos(now.nanos - 200_000_000);
            fix.send_copy(PoseFix { scan_stamp, publish_stamp: now, pose_in_map, rms_m: 0.01, inlier_ratio: 0.9, seq: k, ..Default::default() }).unwrap();
            wake.notify().unwrap();
        }
        match k {
            50 => command.send_copy(cmd(CommandKind::Start, 1)).unwrap(),
            3000 => command.send_copy(cmd(CommandKind::SetGoal, 2)).unwrap(),
            4000 => path.send_copy(*straight_path(2, 0.0)).unwrap(),
            6000 => command.send_copy(cmd(CommandKind::Stop, 3)).unwrap(),
            7000 => command.send_copy(cmd(CommandKind::Start, 4)).unwrap(),
            // Driving by hand between the stop and the restart (Manual, then its deadman at
            // ~6800, then Start from Waiting again).
            6100..=6500 if k.is_multiple_of(50) => command.send_copy(Command::teleop(0.01, 0.05, k)).unwrap(),
            _ => 0,
        };
    }
}

/// Recorder and sim stand-in: drains every output channel, counting samples.
fn drain(prefix: String, ready: Arc<Barrier>, stop: Arc<AtomicBool>) -> [u64; 5] {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let odometry = open::<ipc::Service, Odometry>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let status = open::<ipc::Service, Status>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let timing = open::<ipc::Service, TimingBatch>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    let motor = open::<ipc::Service, MotorDuties>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
    ready.wait();
    let mut counts = [0u64; 5];
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5));
        while odometry.receive().unwrap().is_some() { counts[0] += 1 }
        while let Some(s) = status.receive().unwrap() {
            counts[1] += 1;
            counts[4] += u64::from(s.payload().run_state == shared_types::RunState::Manual as u8);
        }
        while timing.receive().unwrap().is_some() { counts[2] += 1 }
        while motor.receive().unwrap().is_some() { counts[3] += 1 }
    }
    counts
}

#[test]
fn ten_thousand_cycles_with_live_channels_allocate_nothing() {
    let prefix = format!("rt_no_alloc_{}", std::process::id());
    let mut config: shared_types::config::RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    // With the backup relay (issue #17): the cycle then merges two rings per input, which must
    // not allocate either (any core but the main relay's; not pinned without the real-time setup).
    config.realtime.backup_relay_core = Some(1);
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.clone(), motor: Some(MotorBackend::Sim), realtime: false, require_rt: false };

    let mut rt = RtLoop::configure(&opts).unwrap();
    // The peers start after configure, as perception and the recorder may: connecting to them is
    // the relay thread's work, never the cycle's.
    let ready = Arc::new(Barrier::new(3));
    let stop = Arc::new(AtomicBool::new(false));
    let t = { let (p, r, s) = (prefix.clone(), ready.clone(), stop.clone()); std::thread::spawn(move || traffic(p, r, s)) };
    let d = { let (p, r, s) = (prefix.clone(), ready.clone(), stop.clone()); std::thread::spawn(move || drain(p, r, s)) };
    ready.wait();

    let never = AtomicBool::new(false);
    COUNTING.with(|c| c.set(true));
    rt.run(&never, None, Some(10_500));
    COUNTING.with(|c| c.set(false));
    let allocations = ALLOCATIONS.load(Ordering::SeqCst);
    rt.finish();

    stop.store(true, Ordering::Relaxed);
    t.join().unwrap();
    let [odometry, status, timing, motor, manual] = d.join().unwrap();
    let summary = rt.timing().summary();
    let c = rt.controller();
    println!("cycles {} allocations {allocations} odometry {odometry} status {status} timing {timing} motor {motor} counters {:?} plan {:?} state {:?} reason {}", summary.cycles, c.counters(), c.plan(), c.state(), c.reason());
    assert_eq!(summary.cycles, 10_500, "{summary:?}");
    // The traffic really went through the cycle.
    assert!(c.counters().pose_fixes_applied >= 20, "{:?}", c.counters());
    let [fixes, _] = rt.relay_merge().expect("the backup relay ran");
    assert!(fixes.used[1] + fixes.dropped >= 20, "the backup relay's ring was merged: {fixes:?}");
    assert_eq!(c.plan().0, 2, "the second plan was taken");
    assert!(c.goal().is_some(), "SetGoal was seen");
    assert!(manual >= 10, "the teleop commands drove the cycle in Manual ({manual} status samples)");
    assert!(odometry >= 9_000 && status >= 900 && timing >= 90 && motor >= 9_000, "{odometry} {status} {timing} {motor}");
    assert_eq!(allocations, 0, "the cycle allocated");
}
