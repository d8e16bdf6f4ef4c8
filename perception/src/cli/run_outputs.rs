//! What `perception run` publishes (`robot/pose_fix`, `robot/safety`, `robot/path`, `robot/scan`):
//! the publishers, the stamps and the scan record (split from `run.rs`).

use anyhow::Result;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use perception::lidar::LidarScan;
use perception::pipeline::ScanResult;
use shared_types::channel::open;
use shared_types::channels::{safety::flags, PoseFix, Safety, ScanRecord, TimedPath, SCAN_CAPACITY};
use shared_types::{Pose2, Stamp};

use super::input;

/// The process's publishers, and what it last sent on them (sequence numbers, the last verdict).
pub(super) struct Outputs {
    pub(super) pose_fix: Publisher<ipc::Service, PoseFix, ()>,
    pub(super) safety: Publisher<ipc::Service, Safety, ()>,
    pub(super) path: Publisher<ipc::Service, TimedPath, ()>,
    pub(super) scan: Publisher<ipc::Service, ScanRecord, ()>,
    /// Wakes rt-loop's relay after a pose fix or safety verdict (`robot/rt_wake`, issue #17).
    pub(super) rt_wake: Notifier<ipc::Service>,
    /// A pose-fix sample loaned after the previous send, so the loan (p50 9 µs on this machine,
    /// `rt-loop/examples/input_latency`) is not on the path from a fix to rt-loop (issue #17).
    pub(super) next_fix: Option<SampleMutUninit<ipc::Service, core::mem::MaybeUninit<PoseFix>, ()>>,
    pub(super) fix_seq: u64,
    pub(super) safety_seq: u64,
    pub(super) last_safety: Safety,
}

impl Outputs {
    pub(super) fn open(node: &Node<ipc::Service>, p: &str) -> Result<Outputs> {
        Ok(Outputs {
            pose_fix: open::<_, PoseFix>(node, p)?.publisher_builder().create()?,
            safety: open::<_, Safety>(node, p)?.publisher_builder().create()?,
            path: open::<_, TimedPath>(node, p)?.publisher_builder().create()?,
            scan: open::<_, ScanRecord>(node, p)?.publisher_builder().create()?,
            rt_wake: shared_types::channels::rt_wake::open(node, p)?.notifier_builder().create()?,
            next_fix: None,
            fix_seq: 0,
            safety_seq: 0,
            last_safety: Safety::default(),
        })
    }

    /// Sends `fix` (publish stamp set) into the pre-loaned sample, wakes the relay, then loans
    /// the next sample, after the notification.
    /// Publishes `fix`, stamping `publish_stamp` here, on a sample already loaned: the stamp is
    /// the moment of the send, as publish → applied (issue 17) means. Stamped before the loan
    /// and the payload's build, a fix that rt-loop's cycle preempted in between (it runs FIFO on
    /// this core) was counted late for time it had not yet been published (session 9: 127 of
    /// 128 late fixes were sent only after the cycle that should have taken them).
    pub(super) fn send_fix(&mut self, mut fix: PoseFix) -> Result<()> {
        let sample = match self.next_fix.take() {
            Some(sample) => sample,
            None => self.pose_fix.loan_uninit()?,
        };
        fix.publish_stamp = Stamp::now();
        sample.write_payload(fix).send()?;
        let _ = self.rt_wake.notify(); // unheard, the relay's own 1 ms tick still takes it
        self.next_fix = self.pose_fix.loan_uninit().ok();
        Ok(())
    }

    /// Tells the relay that this scan's fix and verdict follow in a few ms, with the CPU this
    /// thread is on (it polls for them then, unless that is its own core: issue #17).
    pub(super) fn scan_started(&self) {
        // SAFETY: no arguments; -1 on failure, then the CPU is unknown.
        let cpu = usize::try_from(unsafe { libc::sched_getcpu() }).ok();
        let _ = self.rt_wake.notify_with_custom_event_id(shared_types::channels::rt_wake::scan_started(cpu));
    }

    pub(super) fn safety(&mut self, mut safety: Safety) -> Result<()> {
        self.safety_seq += 1;
        safety.seq = self.safety_seq;
        // Stamped after the loan, just before the send (as in `send_fix`).
        let sample = self.safety.loan_uninit()?;
        safety.publish_stamp = Stamp::now();
        sample.write_payload(safety).send()?;
        let _ = self.rt_wake.notify(); // unheard, the relay's own 1 ms tick still takes it
        self.last_safety = safety;
        Ok(())
    }

    pub(super) fn path(&mut self, path: &TimedPath) -> Result<()> {
        let mut sample = self.path.loan_uninit()?;
        // SAFETY: `path` is a valid TimedPath; the copy initialises the whole payload.
        let sample = unsafe {
            sample.payload_mut().as_mut_ptr().copy_from_nonoverlapping(path, 1);
            sample.assume_init()
        };
        sample.send()?;
        Ok(())
    }
}

pub(super) fn publish_safety(out: &mut Outputs, scan: &LidarScan, result: &ScanResult, posed: bool, lidar_ok: bool, recovery_flags: u32) -> Result<u32> {
    let verdict = result.too_close;
    // LOST / AMBIGUOUS from global localisation (issue 13).
    let mut f = recovery_flags;
    if result.pose_fix.is_some() && posed {
        f |= flags::LOCALIZED;
    }
    if result.no_path {
        f |= flags::NO_PATH;
    }
    if lidar_ok {
        f |= flags::LIDAR_OK;
    }
    if result.obstacle_on_path {
        f |= flags::OBSTACLE_ON_PATH;
    }
    // The turn zones (too_close.rs): rt-loop refuses turns that way under them.
    if verdict.is_some_and(|v| v.turn_left_blocked) {
        f |= flags::TURN_LEFT_BLOCKED;
    }
    if verdict.is_some_and(|v| v.turn_right_blocked) {
        f |= flags::TURN_RIGHT_BLOCKED;
    }
    let no_path = result.no_path_reason.as_ref().filter(|_| result.no_path);
    let safety = Safety {
        scan_stamp: scan.scan_stamp,
        publish_stamp: Stamp::ZERO,
        nearest_m: verdict.map_or(f64::INFINITY, |v| v.nearest_m),
        beams_inside: verdict.map_or(0, |v| v.beams_inside),
        flags: f,
        seq: 0,
        too_close: verdict.is_some_and(|v| v.too_close),
        no_path_reason: no_path.map_or(0, |n| n.reason.code()),
        blocked_at: no_path.and_then(|n| n.at).map_or([0.0; 2], |[x, y]| [x as f32, y as f32]),
        ..Safety::default()
    };
    // Say why there is no path once when it starts or the reason changes, not every scan.
    if out.last_safety.no_path() != safety.no_path() {
        match (&safety.no_path_text(), no_path) {
            (Some(text), Some(n)) if n.detail.is_empty() => tracing::warn!("no path to the goal: {text}"),
            (Some(text), Some(n)) => tracing::warn!("no path to the goal: {text} ({})", n.detail),
            (Some(text), None) => tracing::warn!("no path to the goal: {text}"),
            (None, _) => tracing::info!("a path to the goal exists again"),
        }
    }
    out.safety(safety)?;
    Ok(f)
}

pub(super) fn fill_record(record: &mut ScanRecord, scan: &LidarScan, guess: Pose2, result: &ScanResult, picked: Stamp) {
    let geometry = input(scan, guess, 0).geometry;
    let ranges = scan.ranges();
    let n = ranges.len().min(SCAN_CAPACITY);
    record.scan_stamp = scan.scan_stamp;
    record.decoded_stamp = scan.received_stamp;
    record.guess_in_map = guess;
    record.pose_in_map = result.pose_in_map;
    record.angle_min = geometry.start_angle;
    record.angle_increment = geometry.angle_increment;
    record.decode_ns = picked.nanos_since(scan.received_stamp);
    record.filter_ns = result.filter_ns;
    record.icp_ns = result.icp_ns;
    record.plan_ns = result.plan_ns;
    record.seq = scan.seq;
    record.sensor_ms = scan.sensor_ms;
    record.ranges_len = n as u32;
    record.ranges_mm[..n].copy_from_slice(&ranges[..n]);
    let np = result.points_in_map.len().min(SCAN_CAPACITY);
    for (dst, src) in record.points.iter_mut().zip(&result.points_in_map[..np]) {
        *dst = [src[0] as f32, src[1] as f32];
    }
    record.points_len = np as u32;
    let no = result.obstacles_in_map.len().min(SCAN_CAPACITY);
    for (dst, src) in record.obstacles.iter_mut().zip(&result.obstacles_in_map[..no]) {
        *dst = [src[0] as f32, src[1] as f32];
    }
    record.obstacles_len = no as u32;
    record.rms_m = result.icp.map_or(f64::NAN, |r| r.rms_m);
    record.localized = result.pose_fix.is_some();
    record.publish_stamp = Stamp::now();
}
