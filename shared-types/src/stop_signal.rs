//! SIGINT/SIGTERM → one flag every process polls, so each can finish its own way (rt-loop writes
//! neutral duties first, design.md). iceoryx2's own handlers are disabled in every node.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by SIGINT or SIGTERM once [`install`] ran.
pub static STOP_REQUESTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_signal: libc::c_int) {
    // Async-signal-safe: a single atomic store.
    STOP_REQUESTED.store(true, Ordering::SeqCst);
}

/// Installs the handlers for SIGINT and SIGTERM. No `SA_RESTART`: a blocking sleep
/// (`clock_nanosleep`, a read) returns EINTR, so the flag is seen at once.
pub fn install() -> std::io::Result<()> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is valid; the handler only stores an atomic.
        unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            if libc::sigaction(signal, &action, core::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
    }
    Ok(())
}

/// True once SIGINT or SIGTERM arrived.
pub fn requested() -> bool {
    STOP_REQUESTED.load(Ordering::SeqCst)
}
