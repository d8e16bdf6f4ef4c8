//! The cycle's edge: inputs popped from the relay's rings (non-blocking, once per cycle) into
//! the controller; outputs pushed into rings the relay sends (`relay.rs`). Opening allocates
//! (configure); [`Io::read`] and the `publish_*` methods are real-time safe: atomics and copies.

use shared_types::channels::{CommandKind, MotorDuties, Odometry, Status, TimingBatch};
use shared_types::Stamp;

use crate::controller::Controller;
use crate::relay::{self, CycleSide, Extra, NextDeadline, RelaySetup, RelayThread};
use crate::relay_backup::{self, BackupRings, BackupSetup, BackupThread};
use crate::relay_merge::{Merge, Source};
// Defined beside the ports that fail with it; `io` depends on `relay`, never the reverse.
pub use crate::relay::IoError;
use crate::relay_trace::{ring_tracer, TraceRecord, Via};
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

/// The backup relay's rings and thread, and the merges of its inputs with the main relay's.
struct Backup {
    rings: BackupRings,
    thread: BackupThread,
    /// Pose fixes, safety verdicts.
    merge: [Merge; 2],
}

/// The cycle's ends of the relay rings, and the relay threads.
pub struct Io {
    rings: CycleSide,
    thread: RelayThread,
    /// `[realtime] backup_relay_core` (issue #17).
    backup: Option<Backup>,
    seen: Seen,
}

impl Io {
    /// Starts the relay thread, which opens every channel under `prefix` (with `sim/motor` when
    /// `with_motor`) and connects to the peers that exist now, and the backup relay when asked.
    pub fn open(prefix: &str, with_motor: bool, relay: RelaySetup, backup: Option<BackupSetup>) -> Result<Io, IoError> {
        let next_deadline = NextDeadline::default();
        // The main relay first: its subscribers then come first in each publisher's list, so a
        // send makes a fix visible to it before the backup's copy is queued (the main relay's
        // window between perception's stamp and a visible sample does not grow), and perception's
        // notify reaches its listener first too.
        let (backup_tracer, backup_trace) = match backup {
            Some(_) => {
                let (tracer, reader) = ring_tracer(Via::Backup);
                (Some(tracer), Some(reader))
            }
            None => (None, None),
        };
        let (rings, thread) = relay::spawn(prefix, with_motor, relay, Extra { next_deadline: next_deadline.clone(), backup_trace })?;
        let backup = match (backup, backup_tracer) {
            (Some(setup), Some(tracer)) => {
                let (rings, thread) = relay_backup::spawn(prefix, setup, next_deadline, tracer)?;
                Some(Backup { rings, thread, merge: [Merge::default(); 2] })
            }
            _ => None,
        };
        Ok(Io { rings, thread, backup, seen: Seen::default() })
    }

    /// The `sim/motor` producer, for the sim backend (once).
    pub fn take_motor(&mut self) -> Option<Producer<MotorDuties>> {
        self.rings.motor.take()
    }

    /// The relay's trace of where it took each input (once; for benchmarks).
    pub fn take_trace(&mut self) -> Option<Consumer<TraceRecord>> {
        self.rings.trace.take()
    }

    /// Sends what is queued and stops the relay threads (end of run; not real-time). The backup
    /// first, so the main relay's last pass keeps the backup's last trace records.
    pub fn finish(&mut self) {
        if let Some(b) = &mut self.backup {
            b.thread.finish();
            let [fix, safety] = b.merge;
            tracing::info!(
                pose_fixes_from_main = fix.used[Source::Main as usize],
                pose_fixes_from_backup = fix.used[Source::Backup as usize],
                pose_fixes_dropped = fix.dropped,
                verdicts_from_main = safety.used[Source::Main as usize],
                verdicts_from_backup = safety.used[Source::Backup as usize],
                verdicts_dropped = safety.dropped,
                "the cycle's merge of the two relays (dropped: the other relay's copy, or older than one used)"
            );
        }
        self.thread.finish();
    }

    /// Pose fixes and safety verdicts the cycle used from the main relay's ring and the backup's,
    /// and the copies it dropped (`None`: no backup relay).
    pub fn merged(&self) -> Option<[Merge; 2]> {
        self.backup.as_ref().map(|b| b.merge)
    }

    /// Everything the relay queued since the last cycle, into `controller`: plans (read in
    /// place, copied once into the controller's buffer), pose fixes and safety in order,
    /// encoders, then commands in order (a start that comes with the first plan finds it).
    pub fn read(&mut self, now: Stamp, controller: &mut Controller) -> Seen {
        let r = &mut self.rings;
        while r.path.pop_with(|path| controller.path(now, path)).is_some() {}
        self.seen.applied_fix_seq = 0;
        (self.seen.safety_publish, self.seen.stop) = (Stamp::ZERO, Stamp::ZERO);
        let seen = &mut self.seen;
        // Only a fix or verdict the controller is given counts as seen: the backup relay's copy
        // of one already used must not count again (a second, one cycle later latency).
        let mut on_fix = |controller: &mut Controller, fix: &shared_types::channels::PoseFix| {
            controller.pose_fix(now, fix);
            seen.pose_fix = seen.pose_fix.max((fix.scan_stamp, fix.publish_stamp));
            seen.applied_fix_seq = fix.seq;
        };
        match &mut self.backup {
            None => {
                while let Some(fix) = r.pose_fix.pop() {
                    on_fix(controller, &fix);
                }
            }
            Some(b) => b.merge[0].drain(&mut r.pose_fix, &mut b.rings.pose_fix, |f| (f.publish_stamp.nanos, f.seq), |fix, _| on_fix(controller, fix)),
        }
        let mut on_safety = |controller: &mut Controller, safety: &shared_types::channels::Safety| {
            controller.safety(now, safety);
            seen.safety_scan = seen.safety_scan.max(safety.scan_stamp);
            seen.safety_publish = seen.safety_publish.max(safety.publish_stamp);
        };
        match &mut self.backup {
            None => {
                while let Some(safety) = r.safety.pop() {
                    on_safety(controller, &safety);
                }
            }
            Some(b) => b.merge[1].drain(&mut r.safety, &mut b.rings.safety, |s| (s.publish_stamp.nanos, s.seq), |safety, _| on_safety(controller, safety)),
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
