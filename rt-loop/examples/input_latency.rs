//! Benchmark (issue #17): how long an input takes from its publisher to the cycle that uses it,
//! through real iceoryx2 channels and the relay thread. A stand-in perception publishes a pose
//! fix and a safety verdict every 100 ms at a random phase against the cycle, each followed by
//! the `robot/rt_wake` notification, and 2 ms before them the scan-started event (with its CPU),
//! as perception does; a stand-in operator sends a stop
//! command every 100 ms, notified as `robot` (`bringup/src/link.rs`) does. Prints rt-loop's
//! `--timing-summary` figures: publish → the wake of the first cycle that used it, and stop →
//! neutral duties written. The real-time setup runs best-effort, as in the binary.
//! Then, per input, why the late ones were late: the relay's trace (`relay_trace.rs`) joined
//! with the cycles' timing records (`rt_loop::relay_report`, which a real run's
//! `RT_LOOP_RELAY_TRACE=FILE` dump also prints).
//! `cargo run --release -p rt-loop --example input_latency [-- SECONDS [WAKE_SPIN_US]]`
//! (`WAKE_SPIN_US`: `[realtime] wake_spin_us` for this run; default the shipped one).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rt_loop::relay_trace::CycleTimes;
use rt_loop::{Options, RtLoop};
use shared_types::channel::open;
use shared_types::channels::{rt_wake, Command, CommandKind, CycleRecord, PoseFix, Safety, TimingBatch};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir};
use shared_types::{Pose2, Stamp};

/// Publishes as perception does; returns, per pose fix, (stamp → loaned, loaned → sent, sent →
/// notified) in µs: the publisher's own part of the latency.
fn peers(prefix: String, seconds: f64, stop: Arc<AtomicBool>) -> anyhow::Result<Vec<[f64; 3]>> {
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()?;
    let fix = open::<ipc::Service, PoseFix>(&node, &prefix)?.publisher_builder().create()?;
    let safety = open::<ipc::Service, Safety>(&node, &prefix)?.publisher_builder().create()?;
    let command = open::<ipc::Service, Command>(&node, &prefix)?.publisher_builder().create()?;
    let wake = rt_wake::open(&node, &prefix)?.notifier_builder().create()?;
    let start = Instant::now();
    let mut k = 0u64;
    let mut costs = Vec::new();
    // Xorshift: the phase against the cycle's grid differs every time.
    let mut noise = 0x9e37_79b9_7f4a_7c15u64;
    while start.elapsed().as_secs_f64() < seconds {
        noise ^= noise << 13;
        noise ^= noise >> 7;
        noise ^= noise << 17;
        std::thread::sleep(Duration::from_micros(33_000 + noise % 1000));
        k += 1;
        let now = Stamp::now();
        match k % 3 {
            0 => {
                // As perception when a scan comes: the event, then ~2 ms of matching.
                // SAFETY: no arguments; -1 on failure.
                let cpu = usize::try_from(unsafe { libc::sched_getcpu() }).ok();
                let _ = wake.notify_with_custom_event_id(rt_wake::scan_started(cpu));
                std::thread::sleep(Duration::from_millis(2));
                let scan_stamp = Stamp::from_nanos(now.nanos - 100_000_000);
                // As perception's run.rs: the stamp, loan, write, send, then the notification.
                let stamp = Stamp::now();
                let sample = fix.loan_uninit()?;
                let loaned = Stamp::now();
                sample.write_payload(PoseFix { scan_stamp, publish_stamp: stamp, pose_in_map: Pose2::default(), rms_m: 0.01, inlier_ratio: 0.9, seq: k, ..Default::default() }).send()?;
                let sent = Stamp::now();
                let _ = wake.notify();
                let us = |a: Stamp, b: Stamp| a.nanos_since(b) as f64 * 1e-3;
                costs.push([us(loaned, stamp), us(sent, loaned), us(Stamp::now(), sent)]);
                // The scan's verdict right after its fix, its last output.
                safety.send_copy(Safety { scan_stamp, publish_stamp: Stamp::now(), nearest_m: 1.0, seq: k, ..Default::default() })?;
                let _ = wake.notify();
            }
            1 => {}
            _ => {
                command.send_copy(Command::new(CommandKind::Stop, Pose2::default(), k))?;
                let _ = wake.notify();
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    Ok(costs)
}

/// Every cycle record on `robot/timing` until `stop`.
fn timing_records(prefix: String, stop: Arc<AtomicBool>) -> anyhow::Result<Vec<CycleRecord>> {
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()?;
    let sub = open::<ipc::Service, TimingBatch>(&node, &prefix)?.subscriber_builder().create()?;
    let mut out = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        while let Some(batch) = sub.receive()? {
            out.extend_from_slice(batch.valid_records());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    while let Some(batch) = sub.receive()? {
        out.extend_from_slice(batch.valid_records());
    }
    Ok(out)
}

fn main() -> anyhow::Result<()> {
    let seconds: f64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(30.0);
    let spin_us: Option<u64> = std::env::args().nth(2).map(|s| s.parse()).transpose()?;
    let prefix = format!("rt_input_latency_{}", std::process::id());
    let mut config: shared_types::config::RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml"))?;
    if let Some(us) = spin_us {
        config.realtime.wake_spin_us = us;
    }
    println!("wake spin {} µs", config.realtime.wake_spin_us);
    let opts = Options {
        config,
        robot: config::load(&repo_configs_dir().join("robot.toml"))?,
        prefix: prefix.clone(),
        motor: Some(MotorBackend::Null),
        realtime: true,
        require_rt: false,
    };
    // The peers first: threads spawned after the real-time setup would inherit its SCHED_FIFO
    // and core. They start publishing once the loop runs.
    let stop = Arc::new(AtomicBool::new(false));
    let peer = {
        let (stop, prefix) = (stop.clone(), prefix.clone());
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(500));
            peers(prefix, seconds, stop)
        })
    };
    let collector = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            timing_records(prefix, stop)
        })
    };
    let mut rt = RtLoop::configure(&opts)?;
    let mut trace = rt.take_relay_trace().ok_or_else(|| anyhow::anyhow!("no relay trace"))?;
    for warning in &rt.rt.warnings {
        eprintln!("warning: {warning}; best-effort");
    }
    rt.run(&stop, None, None);
    rt.finish();
    let costs = peer.join().map_err(|_| anyhow::anyhow!("the peer thread panicked"))??;
    let cycles = collector.join().map_err(|_| anyhow::anyhow!("the timing thread panicked"))??;
    let mut records = Vec::new();
    while let Some(r) = trace.pop() {
        records.push(r);
    }
    let s = rt.timing().summary();
    println!("cycles {} overruns {}  wake p50 {:.1} µs p99 {:.1} µs max {:.1} µs", s.cycles, s.overruns, s.wake_p50_us, s.wake_p99_us, s.wake_max_us);
    println!("pose fix → applied (n {}): p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs  not in the first cycle after publish: {}", s.pose_fixes, s.pose_fix_to_applied_p50_us, s.pose_fix_to_applied_p99_us, s.pose_fix_to_applied_max_us, s.pose_fixes_late);
    println!("safety → applied   (n {}): p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs  not in the first cycle after publish: {}", s.safety_verdicts, s.safety_to_applied_p50_us, s.safety_to_applied_p99_us, s.safety_to_applied_max_us, s.safety_verdicts_late);
    println!("stop → neutral     (n {}): p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs  not in the first cycle after publish: {}", s.stops, s.stop_to_neutral_p50_us, s.stop_to_neutral_p99_us, s.stop_to_neutral_max_us, s.stops_late);
    let part = |i: usize| -> Vec<f64> { costs.iter().map(|c| c[i]).collect() };
    let pc = |v: &[f64], q: f64| shared_types::stats::percentile(v, q).unwrap_or(f64::NAN);
    let (loan, send, notify) = (part(0), part(1), part(2));
    println!(
        "publisher (pose fixes): stamp → loaned p50 {:.1} p99 {:.1} µs; loaned → sent p50 {:.1} p99 {:.1} µs; sent → notify returned p50 {:.1} p99 {:.1} µs",
        pc(&loan, 0.5),
        pc(&loan, 0.99),
        pc(&send, 0.5),
        pc(&send, 0.99),
        pc(&notify, 0.5),
        pc(&notify, 0.99)
    );
    let times: Vec<CycleTimes> = cycles.iter().map(|c| CycleTimes { deadline: c.deadline, wake: c.wake, compute_end: c.compute_end }).collect();
    print!("{}", rt_loop::relay_report::report(&records, &times));
    Ok(())
}
