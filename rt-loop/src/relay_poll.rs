//! How the relay waits and polls (issue #17): the `ppoll` on `robot/rt_wake` and the scan poll.
//! Split from `relay.rs`, which owns the ports and the loop.
//!
//! The scan poll. An event wake costs δ ≈ 40–85 µs on the VM from a fix's send to the relay
//! running (iceoryx2's `notify()` alone takes 47–64 µs), so a fix sent in the last δ before the
//! cycle reads its rings waits one cycle: 3–7 % of fixes, which put p99 publish → applied just
//! above 1 ms. Perception notifies [`rt_wake::scan_started`] when it begins a scan, a few ms
//! before that scan's fix and verdict; the relay then polls the subscribers (`receive()` is a
//! lock-free check) until the scan's last output, its safety verdict, came (or the cap,
//! `[realtime] scan_poll_cap_us`), so δ is the send and one poll (a few µs). It keeps its ticks
//! meanwhile. It runs at the cycle's priority − 10 on `[realtime] relay_core` (shipped: the core
//! that is not the cycle's, with perception pinned to the cycle's by perception.toml
//! `[threads] cores`) and takes that core from every CFS thread there until the poll ends, so
//! it does not poll when perception's thread is on its core (the id says where; an unpinned
//! perception can be) and polls at most once per gap (`scan_poll_gap_us`, ≥ 4 × cap), so a
//! peer that notifies without end costs at most cap / gap of the core.
//!
//! Why off the cycle's core: with the relay next to the cycle, 3–9 % of even polled fixes
//! (in the ring 9–11 µs after publishing) missed their cycle, all published in the ~50 µs before
//! its wake: around each deadline that vCPU ran the cycle's timer, not the spinning relay.
//!
//! No always-on poll window before each deadline (`relay_poll_window_us` until session 9): on the
//! cycle's core it starved perception and made p99 worse, and with the relay on its own core the
//! fixes still late were all sent after the cycle had run (perception, on the cycle's core, was
//! preempted by the cycle's wake between its publish stamp and its send), so no relay poll could
//! have taken them sooner (rt-loop/README.md, issue #17).

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use shared_types::channels::rt_wake;
use shared_types::Stamp;

use crate::relay::{next_tick, PERIOD_NS};
use crate::relay_ports::{Ports, RelaySide};
use crate::relay_trace::Via;


/// Why a scan-started event did not start a poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// Perception's thread was on the relay's core: polling would starve it.
    SameCore,
    /// Perception or the relay did not know its CPU.
    UnknownCpu,
    /// Less than the gap since the last poll began.
    TooSoon,
}

/// Whether a scan started on `perception_cpu` may be polled for by the relay on `own_cpu`,
/// `since_last_ns` after the last poll began (`None`: none yet), polls `gap_ns` apart at least.
pub fn may_poll(perception_cpu: Option<usize>, own_cpu: Option<usize>, since_last_ns: Option<u64>, gap_ns: u64) -> Result<(), Skip> {
    let (Some(p), Some(own)) = (perception_cpu, own_cpu) else {
        return Err(Skip::UnknownCpu);
    };
    if p == own {
        return Err(Skip::SameCore);
    }
    if since_last_ns.is_some_and(|d| d < gap_ns) {
        return Err(Skip::TooSoon);
    }
    Ok(())
}

/// How the scan polls run and what they did, logged when the relay stops.
#[derive(Debug, Default, Clone, Copy)]
pub struct ScanPolls {
    /// The longest poll (ns), `[realtime] scan_poll_cap_us`.
    pub cap_ns: u64,
    /// The least time between two polls' starts (ns), `[realtime] scan_poll_gap_us`.
    pub gap_ns: u64,
    /// Scan-started events heard.
    pub events: u64,
    /// Polls run.
    pub polls: u64,
    /// Polls that ended at the cap, not on the scan's verdict.
    pub capped: u64,
    /// Skipped: perception on the relay's core / CPU unknown / too soon.
    pub skipped: [u64; 3],
    /// Time spent polling (ns), the relay's cost.
    pub spin_ns: u64,
    /// When the last poll began.
    last_start: Option<Stamp>,
}

impl ScanPolls {
    /// No polls yet; at most `cap_ns` each, `gap_ns` apart.
    pub fn new(cap_ns: u64, gap_ns: u64) -> ScanPolls {
        ScanPolls { cap_ns, gap_ns, ..ScanPolls::default() }
    }
}

pub(crate) fn own_cpu() -> Option<usize> {
    // SAFETY: no arguments; -1 on failure.
    usize::try_from(unsafe { libc::sched_getcpu() }).ok()
}

impl Ports {
    /// Waits until `robot/rt_wake` is readable or `timeout_ns` passed ([`wait_readable`]).
    pub(crate) fn wait_for_wake(&self, timeout_ns: u64) -> bool {
        wait_readable(&self.wake, timeout_ns)
    }

    /// Drains the notifications (level-triggered, or the next wait returns at once); returns
    /// the CPU of the last scan-started among them (`Some(None)`: CPU unknown), if any.
    pub(crate) fn take_wakes(&self) -> Option<Option<usize>> {
        let mut scan = None;
        let _ = self.wake.try_wait(|a| {
            if let Some(cpu) = rt_wake::scan_started_on(a.id) {
                scan = Some(cpu);
            }
        });
        scan
    }

    /// The scan poll (module doc), when [`may_poll`] allows it; returns the next tick (the poll
    /// runs the ticks that come due meanwhile).
    pub(crate) fn poll_scan(&self, r: &mut RelaySide, polls: &mut ScanPolls, cpu: Option<usize>, mut tick: Stamp, lead_ns: u64) -> Stamp {
        polls.events += 1;
        let start = Stamp::now();
        if let Err(skip) = may_poll(cpu, own_cpu(), polls.last_start.map(|s| start.nanos_since(s)), polls.gap_ns) {
            polls.skipped[skip as usize] += 1;
            return tick;
        }
        polls.polls += 1;
        polls.last_start = Some(start);
        let cap = start.add_nanos(polls.cap_ns);
        let verdict_seq = r.safety_seq;
        r.trace.pass = (Via::Scan, start);
        let mut now = start;
        // The scan's verdict is its last output; the first verdict after the event is it.
        while r.safety_seq == verdict_seq && now < cap {
            if now >= tick {
                r.trace.pass = (Via::Tick, now);
                self.receive(r);
                self.send(r);
                tick = next_tick(r.deadline.get(), Stamp::now(), PERIOD_NS, lead_ns);
                r.trace.pass = (Via::Scan, start);
            } else {
                self.receive_inputs(r);
                core::hint::spin_loop();
            }
            now = Stamp::now();
        }
        polls.capped += u64::from(r.safety_seq == verdict_seq);
        polls.spin_ns += now.nanos_since(start);
        // The fix's and verdict's notifications were for what this poll took.
        let _ = self.take_wakes();
        tick
    }
}

/// Waits until the `robot/rt_wake` listener `wake` is readable or `timeout_ns` passed; true when
/// readable. `ppoll` on the listener's socket, because its timeout is an hrtimer at ns
/// resolution: iceoryx2 0.10's WaitSet rounds a timeout up to whole milliseconds (`epoll_wait`)
/// and the listener's own timed wait goes by socket timeouts in jiffies, either of which put the
/// relay's tick up to 1 ms after its slot, so inputs taken there waited a cycle (measured: 105 of
/// 197 stop commands late, issue #17). Also the backup relay's only wait (`relay_backup.rs`).
pub(crate) fn wait_readable(wake: &Listener<ipc::Service>, timeout_ns: u64) -> bool {
    // SAFETY: the fd lives as long as the listener, which outlives this call; ppoll only reads it.
    let fd = unsafe { wake.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    let ts = libc::timespec { tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t, tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, core::ptr::null()) };
    n > 0 && pfd.revents & libc::POLLIN != 0
}

/// The relay thread's CPU time so far (ns), for its cost in the stop log.
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid out pointer; the calling thread's clock.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polls_only_off_its_own_core_and_not_more_often_than_the_gap() {
        let gap = 20_000_000;
        assert_eq!(may_poll(Some(0), Some(1), None, gap), Ok(()));
        assert_eq!(may_poll(Some(1), Some(1), None, gap), Err(Skip::SameCore));
        assert_eq!(may_poll(None, Some(1), None, gap), Err(Skip::UnknownCpu));
        assert_eq!(may_poll(Some(0), None, None, gap), Err(Skip::UnknownCpu));
        assert_eq!(may_poll(Some(0), Some(1), Some(gap - 1), gap), Err(Skip::TooSoon));
        assert_eq!(may_poll(Some(0), Some(1), Some(gap), gap), Ok(()));
        assert_eq!(may_poll(Some(0), Some(1), Some(5_000_000), 5_000_000), Ok(()));
    }
}
