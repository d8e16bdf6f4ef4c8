//! Where duties go: the simulator (`sim/motor`), Linux PWM sysfs, or nowhere (timing runs).
//! Opening a backend may allocate and fail; [`Motor::write`] is real-time safe.

pub mod pwm_sysfs;
pub mod sim;

use shared_types::Stamp;

pub use pwm_sysfs::PwmSysfs;
pub use sim::SimMotor;

/// Why a cycle's write did not reach the motors; `Copy` so the cycle can carry it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WriteError {
    /// The PWM sysfs write failed with this errno.
    #[error("PWM sysfs write failed (errno {0})")]
    Sysfs(i32),
    /// The `sim/motor` queue is full: the publishing thread stopped draining it.
    #[error("sim/motor queue full")]
    Publish,
}

/// Why a backend could not be opened (configure time).
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// A sysfs file could not be opened or written.
    #[error("PWM sysfs `{path}`: {action}: {source}")]
    Sysfs {
        /// The file.
        path: std::path::PathBuf,
        /// What was being done.
        action: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The exported channel directory never appeared.
    #[error("PWM sysfs: `{0}` did not appear after export")]
    NotExported(std::path::PathBuf),
}

/// The selected backend.
pub enum Motor {
    /// Publish on `sim/motor`.
    Sim(SimMotor),
    /// Linux PWM sysfs.
    PwmSysfs(PwmSysfs),
    /// Discard.
    Null,
}

impl core::fmt::Debug for Motor {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Motor::Sim(_) => "Motor::Sim",
            Motor::PwmSysfs(_) => "Motor::PwmSysfs",
            Motor::Null => "Motor::Null",
        })
    }
}

impl Motor {
    /// Writes one cycle's duties (0…1, 0.5 neutral). Real-time safe.
    pub fn write(&mut self, stamp: Stamp, seq: u64, duty_left: f64, duty_right: f64) -> Result<(), WriteError> {
        match self {
            Motor::Sim(m) => m.write(stamp, seq, duty_left, duty_right),
            Motor::PwmSysfs(m) => m.write(duty_left, duty_right),
            Motor::Null => Ok(()),
        }
    }

    /// Neutral duties, and for PWM the outputs disabled: every way out ends here (thesis §2).
    pub fn shutdown(&mut self, stamp: Stamp, seq: u64) -> Result<(), WriteError> {
        match self {
            Motor::Sim(m) => m.write(stamp, seq, 0.5, 0.5),
            Motor::PwmSysfs(m) => m.shutdown(),
            Motor::Null => Ok(()),
        }
    }
}
