//! SIGINT/SIGTERM set a flag the cycle polls, so the loop writes neutral duties before it exits
//! (design.md: rt-loop must reach neutral first; iceoryx2's own handlers are disabled). The
//! handler is the one every process uses.

pub use shared_types::stop_signal::{install, STOP_REQUESTED};
