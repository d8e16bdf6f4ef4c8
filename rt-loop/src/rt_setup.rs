//! Real-time setup of design.md "Real-time rules": locked memory, a pre-faulted stack,
//! SCHED_FIFO, a pinned core and `/dev/cpu_dma_latency` held at 0. Configure time only.

use std::fs::File;
use std::io::Write;

use shared_types::config::rt_loop::Realtime;

/// Bytes of stack touched before the cycle starts, so the cycle never page-faults on it.
const PREFAULT_STACK_BYTES: usize = 512 * 1024;

/// A real-time step that could not be done.
#[derive(Debug, thiserror::Error)]
#[error("real-time setup: {step}: {reason}")]
pub struct RtError {
    /// Which step.
    pub step: &'static str,
    /// Why (the OS error, with a hint).
    pub reason: String,
}

/// Holds what must stay alive while running (the `cpu_dma_latency` request lasts while the
/// file is open).
#[derive(Debug, Default)]
pub struct RtGuard {
    _dma_latency: Option<File>,
    /// Steps that failed in best-effort mode.
    pub warnings: Vec<RtError>,
}

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    for i in (0..PREFAULT_STACK_BYTES).step_by(4096) {
        // SAFETY: `i` is in bounds; volatile so the touch is not optimised away.
        unsafe { core::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

fn os_error(step: &'static str, hint: &str) -> RtError {
    RtError { step, reason: format!("{} ({hint})", std::io::Error::last_os_error()) }
}

fn lock_memory() -> Result<(), RtError> {
    // SAFETY: plain syscall with constant flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(os_error("mlockall", "needs CAP_IPC_LOCK or a higher RLIMIT_MEMLOCK"));
    }
    prefault_stack();
    Ok(())
}

fn set_fifo(priority: i32) -> Result<(), RtError> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` is valid; pid 0 is the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(os_error("SCHED_FIFO", "needs CAP_SYS_NICE or an RLIMIT_RTPRIO ≥ the priority"));
    }
    Ok(())
}

/// Pins the calling thread to `core` (also the relay thread's, `relay.rs`). Asked of the kernel
/// directly, not checked against the caller's current mask: the relay's core may lie outside
/// the mask the thread started with (`CPUAffinity=` of a unit), and only the kernel knows
/// whether the core exists and the cpuset allows it.
pub(crate) fn pin(core: usize) -> Result<(), RtError> {
    if !core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        let available: Vec<usize> = core_affinity::get_core_ids().unwrap_or_default().into_iter().map(|c| c.id).collect();
        return Err(RtError { step: "pin core", reason: format!("sched_setaffinity to core {core} failed (the caller may use {available:?}; offline or outside the cpuset?)") });
    }
    Ok(())
}

fn hold_dma_latency() -> Result<File, RtError> {
    let path = "/dev/cpu_dma_latency";
    let mut file = File::options()
        .write(true)
        .open(path)
        .map_err(|e| RtError { step: "cpu_dma_latency", reason: format!("open {path}: {e}") })?;
    file.write_all(&0i32.to_ne_bytes())
        .map_err(|e| RtError { step: "cpu_dma_latency", reason: format!("write {path}: {e}") })?;
    Ok(file)
}

/// Runs every configured step. With `require`, the first failure is returned; otherwise
/// failures are collected as warnings and the loop runs best-effort.
pub fn setup(cfg: &Realtime, require: bool) -> Result<RtGuard, RtError> {
    let mut guard = RtGuard::default();
    let note = |result: Result<(), RtError>, guard: &mut RtGuard| -> Result<(), RtError> {
        match result {
            Err(e) if require => Err(e),
            Err(e) => {
                guard.warnings.push(e);
                Ok(())
            }
            Ok(()) => Ok(()),
        }
    };
    if cfg.lock_memory {
        note(lock_memory(), &mut guard)?;
    }
    note(pin(cfg.core), &mut guard)?;
    note(set_fifo(cfg.priority), &mut guard)?;
    if cfg.cpu_dma_latency {
        match hold_dma_latency() {
            Ok(file) => guard._dma_latency = Some(file),
            Err(e) => note(Err(e), &mut guard)?,
        }
    }
    Ok(guard)
}
