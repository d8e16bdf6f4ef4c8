//! A live observer of a running system: subscribes to the channels under a prefix on its own
//! thread and keeps what it saw, stamped, for the test to check afterwards.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::{MotorDuties, Safety, ScanRecord, Status, TimedPath, Truth};
use shared_types::Stamp;

/// What was seen, in arrival order.
#[derive(Debug, Default, Clone)]
pub struct Seen {
    /// Every `sim/motor` sample.
    pub motor: Vec<MotorDuties>,
    /// Every `sim/truth` sample.
    pub truth: Vec<Truth>,
    /// Every `robot/safety` sample.
    pub safety: Vec<Safety>,
    /// Every `robot/status` sample.
    pub status: Vec<Status>,
    /// (plan id, plan stamp, receive stamp, first point, length) of every `robot/path` sample.
    pub plans: Vec<PlanSeen>,
    /// Every `robot/scan` sample, reduced to what tests check.
    pub scans: Vec<ScanSeen>,
}

/// (plan id, plan stamp, receive stamp, first point, length) of a `robot/path` sample.
pub type PlanSeen = (u64, Stamp, Stamp, (f64, f64), u32);

/// A scan record without its ranges.
#[derive(Debug, Clone)]
pub struct ScanSeen {
    /// Host time of the scan's first step.
    pub scan_stamp: Stamp,
    /// When perception published it.
    pub publish_stamp: Stamp,
    /// Matched against the map.
    pub localized: bool,
    /// Obstacle points in `map`.
    pub obstacles: Vec<[f32; 2]>,
}

/// The observer thread.
pub struct Observer {
    stop: Arc<AtomicBool>,
    seen: Arc<Mutex<Seen>>,
    thread: Option<JoinHandle<()>>,
}

impl Observer {
    /// Starts observing `prefix`.
    pub fn start(prefix: &str) -> Observer {
        let stop = Arc::new(AtomicBool::new(false));
        let seen = Arc::new(Mutex::new(Seen::default()));
        let (prefix, stop2, seen2) = (prefix.to_string(), stop.clone(), seen.clone());
        shared_types::channel::init_iceoryx_logging();
        let thread = std::thread::spawn(move || {
            let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
            let motor = open::<_, MotorDuties>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            let truth = open::<_, Truth>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            let safety = open::<_, Safety>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            let status = open::<_, Status>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            let path = open::<_, TimedPath>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            let scan = open::<_, ScanRecord>(&node, &prefix).unwrap().subscriber_builder().create().unwrap();
            while !stop2.load(Ordering::SeqCst) {
                let mut s = seen2.lock().unwrap();
                while let Ok(Some(m)) = motor.receive() {
                    s.motor.push(*m.payload());
                }
                while let Ok(Some(t)) = truth.receive() {
                    s.truth.push(*t.payload());
                }
                while let Ok(Some(v)) = safety.receive() {
                    s.safety.push(*v.payload());
                }
                while let Ok(Some(v)) = status.receive() {
                    s.status.push(*v.payload());
                }
                while let Ok(Some(p)) = path.receive() {
                    let p = p.payload();
                    let first = p.points[0];
                    s.plans.push((p.plan_id, p.stamp, Stamp::now(), (first.x, first.y), p.len));
                }
                while let Ok(Some(r)) = scan.receive() {
                    let r = r.payload();
                    let n = (r.obstacles_len as usize).min(r.obstacles.len());
                    s.scans.push(ScanSeen { scan_stamp: r.scan_stamp, publish_stamp: r.publish_stamp, localized: r.localized, obstacles: r.obstacles[..n].to_vec() });
                }
                drop(s);
                // Motor samples arrive at 1 kHz into a buffer of 8: poll often enough.
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        Observer { stop, seen, thread: Some(thread) }
    }

    /// A copy of everything seen so far.
    pub fn snapshot(&self) -> Seen {
        self.seen.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Stops and returns everything seen.
    pub fn finish(mut self) -> Seen {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.snapshot()
    }
}

impl Drop for Observer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
