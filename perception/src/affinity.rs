//! CPU affinity of perception's threads (`[threads] cores` of perception.toml, issue #17).
//!
//! Set on the main thread: a thread inherits the mask in force when it starts, so `perception
//! run` sets `search_cores` before starting the global search and `cores` before the lidar
//! driver. On a 2-core robot the shipped configs put the per-scan path on rt-loop's cycle core,
//! where the SCHED_FIFO cycle preempts it (≤ ~2 % of that core), and the search with rt-loop's
//! relay on the other, where the relay's bounded scan poll (rt-loop/src/relay_poll.rs) never
//! spins over the thread that publishes the fix.

/// The affinity could not be set.
#[derive(Debug, thiserror::Error)]
pub enum AffinityError {
    /// A listed CPU is not one this process may use (offline, or outside its cpuset).
    #[error("CPU {cpu} is not available to this process (available: {available:?})")]
    Unavailable {
        /// The CPU asked for.
        cpu: usize,
        /// What the process may use.
        available: Vec<usize>,
    },
    /// The kernel refused.
    #[error("{call} failed: {reason}")]
    Os {
        /// Which call.
        call: &'static str,
        /// The OS error.
        reason: String,
    },
}

/// The CPUs the calling thread may run on.
pub fn current() -> Result<Vec<usize>, AffinityError> {
    // SAFETY: an all-zero cpu_set_t is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    // SAFETY: valid out pointer of the size given; pid 0 is the calling thread.
    if unsafe { libc::sched_getaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0 {
        return Err(AffinityError::Os { call: "sched_getaffinity", reason: std::io::Error::last_os_error().to_string() });
    }
    // SAFETY: `set` is initialised; CPU_ISSET only reads it, for i < CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize).filter(|&i| unsafe { libc::CPU_ISSET(i, &set) }).collect())
}

/// Restricts the calling thread, and every thread it starts afterwards, to `cores`; empty:
/// leaves the affinity as it is. Every listed CPU must exist and be allowed by the cpuset; the
/// calling thread's current mask does not limit it (`perception run` moves from `search_cores`
/// to `cores`). On failure the mask is left as it was.
pub fn pin_to(cores: &[usize]) -> Result<(), AffinityError> {
    if cores.is_empty() {
        return Ok(());
    }
    let before = current()?;
    if let Some(&cpu) = cores.iter().find(|&&c| c >= libc::CPU_SETSIZE as usize) {
        return Err(AffinityError::Unavailable { cpu, available: before });
    }
    set(cores)?;
    // The kernel keeps what the cpuset allows of the mask (EINVAL only when that is nothing).
    let after = current()?;
    if let Some(&cpu) = cores.iter().find(|c| !after.contains(c)) {
        let _ = set(&before);
        return Err(AffinityError::Unavailable { cpu, available: after });
    }
    Ok(())
}

fn set(cores: &[usize]) -> Result<(), AffinityError> {
    // SAFETY: an all-zero cpu_set_t is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    for &c in cores {
        // SAFETY: c < CPU_SETSIZE (checked by the caller or read from the kernel).
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: valid set of the size given; pid 0 is the calling thread.
    if unsafe { libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        let reason = std::io::Error::last_os_error();
        if reason.raw_os_error() == Some(libc::EINVAL) {
            return Err(AffinityError::Unavailable { cpu: cores[0], available: current()? });
        }
        return Err(AffinityError::Os { call: "sched_setaffinity", reason: reason.to_string() });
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
            assert!(e.to_string().contains("CPU 1023 is not available"), "{e}");
            assert_eq!(current().unwrap(), vec![one], "a failed pin leaves it as it was");
            // Not limited by the current mask: from the last CPU to the first.
            pin_to(&[all[0]]).unwrap();
            assert_eq!(current().unwrap(), vec![all[0]]);
            pin_to(&[one]).unwrap();
            pin_to(&[]).unwrap();
            assert_eq!(current().unwrap(), vec![one], "empty leaves it as it was");
        })
        .join()
        .unwrap();
    }
}
