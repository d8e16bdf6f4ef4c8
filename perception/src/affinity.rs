//! CPU affinity of perception's threads (`[threads] cores` of perception.toml, issue #17).
//!
//! Set on the main thread before any other starts: the lidar driver, the global search and
//! whatever iceoryx2 starts inherit it, so one call places every thread. On a 2-core robot the
//! shipped configs put perception on rt-loop's cycle core, where the SCHED_FIFO cycle preempts
//! it (≤ ~2 % of that core), and rt-loop's relay on the other, where its bounded scan poll
//! (rt-loop/src/relay_poll.rs) then never spins over a perception thread.

/// The affinity could not be set.
#[derive(Debug, thiserror::Error)]
pub enum AffinityError {
    /// A listed CPU is not one this process may use (offline, or outside its cpuset).
    #[error("threads.cores: CPU {cpu} is not available to this process (available: {available:?})")]
    Unavailable {
        /// The CPU asked for.
        cpu: usize,
        /// What the process may use.
        available: Vec<usize>,
    },
    /// The kernel refused.
    #[error("threads.cores: {call} failed: {reason}")]
    Os {
        /// Which call.
        call: &'static str,
        /// The OS error.
        reason: String,
    },
}

fn os(call: &'static str) -> AffinityError {
    AffinityError::Os { call, reason: std::io::Error::last_os_error().to_string() }
}

/// The CPUs the calling thread may run on.
pub fn current() -> Result<Vec<usize>, AffinityError> {
    // SAFETY: an all-zero cpu_set_t is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    // SAFETY: valid out pointer of the size given; pid 0 is the calling thread.
    if unsafe { libc::sched_getaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0 {
        return Err(os("sched_getaffinity"));
    }
    // SAFETY: `set` is initialised; CPU_ISSET only reads it, for i < CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize).filter(|&i| unsafe { libc::CPU_ISSET(i, &set) }).collect())
}

/// Restricts the calling thread, and every thread it starts afterwards, to `cores`; empty:
/// leaves the affinity as it is. Every listed CPU must be available.
pub fn pin_to(cores: &[usize]) -> Result<(), AffinityError> {
    if cores.is_empty() {
        return Ok(());
    }
    let available = current()?;
    if let Some(&cpu) = cores.iter().find(|c| !available.contains(c)) {
        return Err(AffinityError::Unavailable { cpu, available });
    }
    // SAFETY: an all-zero cpu_set_t is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    for &c in cores {
        // SAFETY: c is an available CPU, so below CPU_SETSIZE.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: valid set of the size given; pid 0 is the calling thread.
    if unsafe { libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(os("sched_setaffinity"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap (developers' guide)
    use super::*;

    #[test]
    fn threads_started_after_pinning_inherit_the_cores_and_a_missing_cpu_is_named() {
        // On a thread of its own, so the test harness's other threads keep their affinity.
        std::thread::spawn(|| {
            let all = current().unwrap();
            let one = *all.last().unwrap();
            pin_to(&[one]).unwrap();
            assert_eq!(current().unwrap(), vec![one]);
            let child = std::thread::spawn(current).join().unwrap().unwrap();
            assert_eq!(child, vec![one], "a thread started later inherits the affinity");
            // SAFETY: no arguments.
            assert_eq!(unsafe { libc::sched_getcpu() }, one as i32);
            let e = pin_to(&[1023]).unwrap_err();
            assert!(e.to_string().contains("threads.cores: CPU 1023 is not available"), "{e}");
            assert_eq!(current().unwrap(), vec![one], "a failed pin leaves it as it was");
            pin_to(&[]).unwrap();
            assert_eq!(current().unwrap(), vec![one], "empty leaves it as it was");
        })
        .join()
        .unwrap();
    }
}
