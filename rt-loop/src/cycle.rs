//! The hard loop (style.md: "one short, readable file"): `configure` once — config, channels,
//! motor backend, real-time setup; may allocate and fail — then `read → update → write` at
//! absolute 1 kHz deadlines on CLOCK_MONOTONIC (design.md "Real-time rules", thesis §8).

use std::sync::atomic::{AtomicBool, Ordering};

use shared_types::channels::timing::flags as cycle_flags;
use shared_types::channels::{CycleRecord, Odometry, Status, TIMING_BATCH};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{RobotConfig, RtLoopConfig};
use shared_types::{Pose2, Stamp};

use crate::controller::{Controller, Output};
use crate::io::{Io, IoError, Seen};
use crate::relay::RelaySetup;
use crate::relay_backup::{self, BackupSetup};
use crate::motor::{Motor, OpenError, PwmSysfs, SimMotor};
use crate::rt_setup::{self, RtError, RtGuard};
use crate::timing::{HistogramError, Input, TimingStats};

/// Everything `configure` needs.
#[derive(Debug, Clone)]
pub struct Options {
    /// `configs/rt-loop.toml`, parsed.
    pub config: RtLoopConfig,
    /// `configs/robot.toml`, parsed.
    pub robot: RobotConfig,
    /// Service name prefix.
    pub prefix: String,
    /// Overrides `motor.backend`.
    pub motor: Option<MotorBackend>,
    /// Run the real-time setup (tests in parallel switch it off).
    pub realtime: bool,
    /// Refuse to run without every real-time step.
    pub require_rt: bool,
}

/// Why rt-loop could not be configured.
#[derive(Debug, thiserror::Error)]
pub enum ConfigureError {
    /// Channels.
    #[error(transparent)]
    Io(#[from] IoError),
    /// Motor backend.
    #[error(transparent)]
    Motor(#[from] OpenError),
    /// Real-time setup with `--require-rt`.
    #[error(transparent)]
    Realtime(#[from] RtError),
    /// Histograms.
    #[error(transparent)]
    Timing(#[from] HistogramError),
}

/// The configured loop.
pub struct RtLoop {
    io: Io,
    motor: Motor,
    controller: Controller,
    timing: TimingStats,
    /// Records in the timing batch being filled.
    batch_fill: usize,
    period_ns: u64,
    /// The wake spin (ns, `[realtime] wake_spin_us`; 0: sleep to the deadline), [`wait_until`].
    spin_ns: u64,
    /// Wake stamp of the previous cycle (zero before the first).
    last_wake: Stamp,
    status_every: u64,
    cycle: u64,
    /// What the real-time setup did not manage (best-effort mode).
    pub rt: RtGuard,
}

impl RtLoop {
    /// Opens channels and the motor backend (duties neutral), then the real-time setup.
    pub fn configure(opts: &Options) -> Result<RtLoop, ConfigureError> {
        let cfg = &opts.config;
        let backend = opts.motor.unwrap_or(cfg.motor.backend);
        // The relay runs below the cycle's priority, so on the cycle's core it never delays a
        // cycle; shipped it has a core of its own (`relay_core`, relay.rs `RelaySetup::core`).
        let rt = &cfg.realtime;
        let relay = RelaySetup {
            priority: opts.realtime.then_some((rt.priority - 10).max(1)),
            core: opts.realtime.then_some(rt.relay_core.unwrap_or(rt.core)),
            require: opts.require_rt,
            scan_poll_cap_ns: rt.scan_poll_cap_us * 1000,
            scan_poll_gap_ns: rt.scan_poll_gap_us * 1000,
            backup_only: relay_backup::backup_only(rt.backup_relay_core.is_some()),
        };
        // The backup relay (issue #17): 20 below the cycle, 10 below the main relay, above
        // perception's SCHED_OTHER threads on the cycle's core (relay_backup.rs).
        let backup_relay = rt.backup_relay_core.map(|core| BackupSetup { priority: opts.realtime.then_some((rt.priority - 20).max(1)), core: opts.realtime.then_some(core), require: opts.require_rt });
        let mut io = Io::open(&opts.prefix, backend == MotorBackend::Sim, relay, backup_relay)?;
        let motor = match (backend, io.take_motor()) {
            (MotorBackend::Sim, Some(duties)) => Motor::Sim(SimMotor::new(duties)),
            (MotorBackend::Sim, None) => return Err(ConfigureError::Io(IoError::Node("no sim/motor queue".into()))),
            (MotorBackend::PwmSysfs, _) => Motor::PwmSysfs(PwmSysfs::open(&cfg.motor.pwm)?),
            (MotorBackend::Null, _) => Motor::Null,
        };
        let period_ns = (1e9 / cfg.cycle.rate_hz).round() as u64;
        let rt = if opts.realtime { rt_setup::setup(&cfg.realtime, opts.require_rt)? } else { RtGuard::default() };
        Ok(RtLoop {
            io,
            motor,
            controller: Controller::new(cfg, &opts.robot, Pose2::default()),
            timing: TimingStats::new()?,
            batch_fill: 0,
            period_ns,
            spin_ns: cfg.realtime.wake_spin_us * 1000,
            last_wake: Stamp::ZERO,
            status_every: (cfg.cycle.rate_hz / 100.0).round().max(1.0) as u64,
            cycle: 0,
            rt,
        })
    }

    /// Cycles until `stop` is set, `until` passes or `max_cycles` ran, then writes neutral.
    /// Never allocates.
    pub fn run(&mut self, stop: &AtomicBool, until: Option<Stamp>, max_cycles: Option<u64>) {
        let mut deadline = Stamp::now().add_nanos(self.period_ns);
        self.io.set_next_deadline(deadline);
        let first = self.cycle;
        while !stop.load(Ordering::Relaxed)
            && until.is_none_or(|end| deadline <= end)
            && max_cycles.is_none_or(|n| self.cycle - first < n)
        {
            let Some(timer) = wait_until(deadline, self.spin_ns, stop) else {
                continue; // a signal: re-check the stop flag, else sleep on to the same deadline
            };
            let wake = Stamp::now();
            self.cycle(deadline, wake);
            let done = Stamp::now();
            self.timing.record(wake.nanos_since(deadline), done.nanos_since(wake));
            self.timing.record_timer(timer, deadline, self.spin_ns);
            let missed;
            (deadline, missed) = next_deadline(deadline, done, self.period_ns);
            self.io.set_next_deadline(deadline);
            self.timing.overruns += missed;
        }
        self.shutdown();
    }

    /// One cycle: read → update → write. The step is the time since the previous cycle's wake
    /// ([`measured_step`]), so a late cycle advances by what really passed.
    pub fn cycle(&mut self, deadline: Stamp, wake: Stamp) {
        let (step_ns, flags) = measured_step(self.last_wake, wake, self.period_ns);
        let last_wake = core::mem::replace(&mut self.last_wake, wake);
        let seen = self.io.read(wake, &mut self.controller);
        let out = self.controller.step(wake, step_ns as f64 * 1e-9);
        if self.motor.write(wake, self.cycle, out.duty_left, out.duty_right).is_err() {
            self.controller.motor_failed();
        }
        self.input_latencies(&seen, last_wake, wake, out);
        let pose = self.controller.model_pose();
        let state = self.controller.state() as u8;
        self.io.publish_odometry(Odometry { stamp: wake, pose_in_map: pose, v: out.v, omega: out.omega, seq: self.cycle, run_state: state, reserved: [0; 7] });
        if self.cycle.is_multiple_of(self.status_every) {
            self.io.publish_status(self.status(wake));
        }
        let record = CycleRecord {
            deadline,
            wake,
            compute_end: Stamp::now(),
            pose_fix_scan_stamp: seen.pose_fix.0,
            pose_fix_publish_stamp: seen.pose_fix.1,
            safety_scan_stamp: seen.safety_scan,
            cycle: self.cycle,
            applied_pose_fix_seq: seen.applied_fix_seq,
            step_ns,
            flags,
            reserved: 0,
        };
        // Filled in place, one record per cycle: no 6.4 kB copy in any one cycle.
        if let Some(batch) = self.io.timing_batch() {
            batch.len = (self.batch_fill + 1) as u32;
            batch.records[self.batch_fill] = record;
            self.batch_fill += 1;
            if self.batch_fill == TIMING_BATCH {
                self.io.publish_timing();
                self.batch_fill = 0;
            }
        } else {
            self.batch_fill = 0; // the recorder fell behind: this batch is lost
        }
        self.cycle += 1;
    }

    /// Publish → use of this cycle's inputs, for `--timing-summary` (issue #17). An input is
    /// late when the previous cycle had already started after it was published (it should have
    /// been used there). The stop's latency ends at the neutral duties' write.
    fn input_latencies(&mut self, seen: &Seen, last_wake: Stamp, wake: Stamp, out: Output) {
        let late = |published: Stamp| !last_wake.is_zero() && published < last_wake;
        if seen.applied_fix_seq != 0 && !seen.pose_fix.1.is_zero() {
            self.timing.input(Input::PoseFix, wake.nanos_since(seen.pose_fix.1), late(seen.pose_fix.1));
        }
        if !seen.safety_publish.is_zero() {
            self.timing.input(Input::Safety, wake.nanos_since(seen.safety_publish), late(seen.safety_publish));
        }
        if !seen.stop.is_zero() && (out.duty_left, out.duty_right) == (0.5, 0.5) {
            self.timing.input(Input::Stop, Stamp::now().nanos_since(seen.stop), late(seen.stop));
        }
    }

    fn status(&self, now: Stamp) -> Status {
        let c = &self.controller;
        let (plan_id, index) = c.plan();
        let counters = c.counters();
        let out = c.output();
        Status {
            stamp: now,
            goal: c.goal().unwrap_or_default(),
            pose_in_map: c.model_pose(),
            duty_left: out.duty_left,
            duty_right: out.duty_right,
            cycles: self.cycle,
            overruns: self.timing.overruns,
            rejected_inputs: counters.rejected_inputs,
            pose_fixes_applied: counters.pose_fixes_applied,
            plan_id,
            path_index: index as u32,
            run_state: c.state() as u8,
            has_goal: c.goal().is_some(),
            flags: c.status_flags(),
            reserved: [0; 1],
            reason: c.reason(),
            stops: c.stops(),
        }
    }

    /// Neutral duties (and PWM disabled), a last status and the last, partial timing batch
    /// (its `len` says how many records it holds), so a recording has every cycle that ran.
    /// Called on every way out.
    pub fn shutdown(&mut self) {
        let now = Stamp::now();
        let _ = self.motor.shutdown(now, self.cycle);
        let mut status = self.status(now);
        (status.duty_left, status.duty_right) = (0.5, 0.5);
        self.io.publish_status(status);
        if self.batch_fill > 0 {
            self.io.publish_timing();
            self.batch_fill = 0;
        }
    }

    /// After [`RtLoop::run`]: sends what is still queued (the neutral duties among it) and stops
    /// the publishing thread. Not real-time.
    pub fn finish(&mut self) {
        self.io.finish();
    }

    /// The motor backend (for the panic hook's neutral writes).
    pub fn motor(&self) -> &Motor {
        &self.motor
    }

    /// The timing statistics so far.
    pub fn timing(&self) -> &TimingStats {
        &self.timing
    }

    /// The relay's record of where it was when it took each input (once; benchmarks drain it,
    /// `examples/input_latency.rs`). Configure time.
    pub fn take_relay_trace(&mut self) -> Option<crate::spsc::Consumer<crate::relay_trace::TraceRecord>> {
        self.io.take_trace()
    }

    /// What the cycle's merge of the two relays' pose fixes and verdicts did (`None`: no backup
    /// relay, `[realtime] backup_relay_core`).
    pub fn relay_merge(&self) -> Option<[crate::relay_merge::Merge; 2]> {
        self.io.merged()
    }

    /// Outputs dropped because the relay thread fell behind.
    pub fn dropped_outputs(&self) -> u64 {
        self.io.dropped_outputs()
    }

    /// The controller (tests inspect it).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
}

/// The longest step one cycle takes (ns): a longer gap between wakes (the process was stopped,
/// the VM froze) advances the model, trajectory and controllers by this much only. The stalls
/// seen on a busy VM last a few ms, up to tens (issue #17); 100 ms is a third of the heartbeat
/// timeout, so perception's verdicts still reach the state machine in time. Integrating the held
/// command over a longer blind gap would only trade one model error for another — the robot may
/// have been stopped by its driver meanwhile — and either is corrected by the next pose fixes
/// like any model error (thesis §8); the cycle is flagged [`cycle_flags::STEP_BOUNDED`].
pub const MAX_STEP_NS: u64 = 100_000_000;

/// The step of a cycle that woke at `wake` after one that woke at `last_wake` (zero: first
/// cycle), bounded to [`MAX_STEP_NS`], and its [`cycle_flags`]. A cycle less than 1.5 periods
/// after the last is a normal one (wake jitter only) and steps by the measured gap too.
pub fn measured_step(last_wake: Stamp, wake: Stamp, period_ns: u64) -> (u64, u32) {
    if last_wake.is_zero() || wake <= last_wake {
        return (period_ns, 0);
    }
    let gap = wake.nanos_since(last_wake);
    let mut flags = 0;
    if 2 * gap > 3 * period_ns {
        flags |= cycle_flags::LONG_STEP;
    }
    if gap > MAX_STEP_NS {
        flags |= cycle_flags::STEP_BOUNDED;
    }
    (gap.min(MAX_STEP_NS), flags)
}

/// The deadline after `deadline` that is still ahead of `done`, and how many were missed: a
/// late cycle skips deadlines but stays on the grid, so overruns never turn into drift.
pub fn next_deadline(deadline: Stamp, done: Stamp, period_ns: u64) -> (Stamp, u64) {
    let next = deadline.add_nanos(period_ns);
    if done < next {
        return (next, 0);
    }
    let missed = done.nanos_since(next) / period_ns + 1;
    (next.add_nanos(missed * period_ns), missed)
}

/// The longest a wake spin may run past its `spin_ns` (ns): only a clock that jumped could get
/// there, and the cycle then starts rather than keep its core.
const SPIN_CAP_NS: u64 = 50_000;

/// Waits for the absolute `deadline`: sleeps until `spin_ns` before it, then busy-waits on
/// CLOCK_MONOTONIC (the vDSO: no syscall) for the rest. Returns when the sleep ended (the timer's
/// wake), or `None` when a signal interrupted the sleep or set `stop` during the spin.
///
/// Why spin (issue #17): on this VM `clock_nanosleep` returns p50 ~25 µs and p99 60–110 µs after
/// its deadline (the VM's timer path), and publish → applied is measured to the cycle's wake, so
/// a fix published just after a cycle read its rings waited a period plus that latency: p99 just
/// over 1 ms. Waking `spin_ns` early and spinning starts the cycle within ~1 µs of its deadline
/// whenever the timer's latency is below `spin_ns`; above it the cycle starts at the timer's wake,
/// as without the spin. The spin is the cycle's own SCHED_FIFO time on its core (`spin_ns` per
/// period), allocates nothing and takes no lock; it never runs longer than `spin_ns` +
/// [`SPIN_CAP_NS`]. `spin_ns` = 0: sleep to the deadline, no spin (thesis §8's plain timer).
fn wait_until(deadline: Stamp, spin_ns: u64, stop: &AtomicBool) -> Option<Stamp> {
    let ts = Stamp::from_nanos(deadline.nanos.saturating_sub(spin_ns)).to_timespec();
    // SAFETY: `ts` is a valid timespec; no remainder is needed with TIMER_ABSTIME.
    let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
    // EINVAL cannot happen for a normalised timespec; any other result means "go on".
    if rc == libc::EINTR {
        return None;
    }
    let timer = Stamp::now();
    let mut now = timer;
    while now < deadline && now.nanos_since(timer) <= spin_ns + SPIN_CAP_NS {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        core::hint::spin_loop();
        now = Stamp::now();
    }
    Some(timer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overruns_skip_deadlines_on_the_grid() {
        let ms = 1_000_000;
        let t0 = Stamp::from_nanos(1_000 * ms);
        assert_eq!(next_deadline(t0, t0.add_nanos(ms / 2), ms), (t0.add_nanos(ms), 0));
        // Done exactly at the next deadline: it is missed (cannot be slept until).
        assert_eq!(next_deadline(t0, t0.add_nanos(ms), ms), (t0.add_nanos(2 * ms), 1));
        // 3.5 periods late: three deadlines missed, the next is still on the 1 ms grid.
        assert_eq!(next_deadline(t0, t0.add_nanos(3 * ms + ms / 2), ms), (t0.add_nanos(4 * ms), 3));
    }

    #[test]
    fn steps_are_the_measured_gap_flagged_and_bounded() {
        let ms = 1_000_000;
        let t0 = Stamp::from_nanos(1_000 * ms);
        assert_eq!(measured_step(Stamp::ZERO, t0, ms), (ms, 0), "first cycle: one period");
        assert_eq!(measured_step(t0, t0.add_nanos(ms + 40_000), ms), (ms + 40_000, 0), "jitter only");
        assert_eq!(measured_step(t0, t0.add_nanos(50 * ms), ms), (50 * ms, cycle_flags::LONG_STEP));
        assert_eq!(measured_step(t0, t0.add_nanos(MAX_STEP_NS + ms), ms), (MAX_STEP_NS, cycle_flags::LONG_STEP | cycle_flags::STEP_BOUNDED));
        assert_eq!(measured_step(t0, t0, ms), (ms, 0), "a clock that did not move");
    }
}
