//! The cycle's edge: inputs popped from the relay's rings (non-blocking, once per cycle) into
//! the controller; outputs pushed into rings the relay sends (`relay.rs`). Opening allocates
//! (configure); [`Io::read`] and the `publish_*` methods are real-time safe: atomics and copies.

use shared_types::channels::{CommandKind, MotorDuties, Odometry, Status, TimingBatch};
use shared_types::Stamp;

use crate::controller::Controller;
use crate::relay::{self, CycleSide, RelaySetup, RelayThread};
// Defined beside the ports that fail with it; `io` depends on `relay`, never the reverse.
pub use crate::relay::IoError;
use crate::relay_trace::TraceRecord;
use crate::spsc::{Consumer, Producer};

/// What the cycle read, for its timing record.
#[derive(Debug, Clone, Copy, Default)]
pub struct Seen {
    /// Scan and publish stamps of the newest pose fix received so far.
    pub pose_fix: (Stamp, Stamp),
    /// Scan stamp of the newest safety message.
    pub safety_scan: Stamp,
    /// Seq of the last pose fix received this cycle (0: none).
    pub applied_fix_seq: u64,
    /// Publish stamp of the newest safety verdict received this cycle (zero: none).
    pub safety_publish: Stamp,
    /// Stamp of the newest stop command received this cycle (zero: none).
    pub stop: Stamp,
}

/// The cycle's ends of the relay rings, and the relay thread.
pub struct Io {
    rings: CycleSide,
    thread: RelayThread,
    seen: Seen,
}

impl Io {
    /// Starts the relay thread, which opens every channel under `prefix` (with `sim/motor` when
    /// `with_motor`) and connects to the peers that exist now.
    pub fn open(prefix: &str, with_motor: bool, relay: RelaySetup) -> Result<Io, IoError> {
        let (rings, thread) = relay::spawn(prefix, with_motor, relay)?;
        Ok(Io { rings, thread, seen: Seen::default() })
    }

    /// The `sim/motor` producer, for the sim backend (once).
    pub fn take_motor(&mut self) -> Option<Producer<MotorDuties>> {
        self.rings.motor.take()
    }

    /// The relay's trace of where it took each input (once; for benchmarks).
    pub fn take_trace(&mut self) -> Option<Consumer<TraceRecord>> {
        self.rings.trace.take()
    }

    /// Sends what is queued and stops the relay thread (end of run; not real-time).
    pub fn finish(&mut self) {
        self.thread.finish();
    }

    /// Everything the relay queued since the last cycle, into `controller`: plans (read in
    /// place, copied once into the controller's buffer), pose fixes and safety in order,
    /// encoders, then commands in order (a start that comes with the first plan finds it).
    pub fn read(&mut self, now: Stamp, controller: &mut Controller) -> Seen {
        let r = &mut self.rings;
        while r.path.pop_with(|path| controller.path(now, path)).is_some() {}
        self.seen.applied_fix_seq = 0;
        (self.seen.safety_publish, self.seen.stop) = (Stamp::ZERO, Stamp::ZERO);
        while let Some(fix) = r.pose_fix.pop() {
            controller.pose_fix(now, &fix);
            self.seen.pose_fix = self.seen.pose_fix.max((fix.scan_stamp, fix.publish_stamp));
            self.seen.applied_fix_seq = fix.seq;
        }
        while let Some(safety) = r.safety.pop() {
            controller.safety(now, &safety);
            self.seen.safety_scan = self.seen.safety_scan.max(safety.scan_stamp);
            self.seen.safety_publish = self.seen.safety_publish.max(safety.publish_stamp);
        }
        while let Some(counts) = r.encoder.pop() {
            controller.encoder(now, &counts);
        }
        while let Some(command) = r.command.pop() {
            controller.command(now, &command);
            if command.kind == CommandKind::Stop as u32 {
                self.seen.stop = self.seen.stop.max(command.stamp);
            }
        }
        self.seen
    }

    /// Tells the relay when the cycle reads next, so it ticks just before (one atomic store).
    pub fn set_next_deadline(&self, deadline: Stamp) {
        self.rings.next_deadline.set(deadline);
    }

    /// Queues the model pose (every cycle). A full ring means the relay fell behind: the value
    /// is dropped and counted, the cycle never waits.
    pub fn publish_odometry(&mut self, odometry: Odometry) {
        self.rings.odometry.push(odometry);
    }

    /// Queues the status (100 Hz).
    pub fn publish_status(&mut self, status: Status) {
        self.rings.status.push(status);
    }

    /// The timing batch being filled, in place in its ring slot (`None`: the relay fell behind).
    pub fn timing_batch(&mut self) -> Option<&mut TimingBatch> {
        self.rings.timing.slot()
    }

    /// Queues the filled timing batch (every 100 cycles).
    pub fn publish_timing(&mut self) {
        self.rings.timing.commit();
    }

    /// Outputs dropped because the relay fell behind.
    pub fn dropped_outputs(&self) -> u64 {
        self.rings.odometry.dropped() + self.rings.status.dropped() + self.rings.timing.dropped()
    }
}
