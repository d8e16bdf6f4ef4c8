//! `configs/rt-loop.toml`: the 1 kHz process (thesis §8–§9).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{Problems, RobotConfig, Validate};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtLoopConfig {
    /// The cycle.
    pub cycle: Cycle,
    /// Path-following and correction loops.
    pub control: Control,
    /// Motion limits.
    pub limits: Limits,
    /// The run's phases.
    pub run: Run,
    /// Safety stops.
    pub safety: Safety,
    /// Driving by hand (teleop, issue 12).
    pub manual: Manual,
    /// Real-time setup.
    pub realtime: Realtime,
    /// Where duties go.
    pub motor: Motor,
}

/// `[cycle]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cycle {
    /// Loop rate (Hz); 1000 on the robot.
    pub rate_hz: f64,
}

/// Which loop closes the path-following control (thesis §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlMode {
    /// PD against the model pose, model pulled to the laser pose at the scan's stamp (thesis §8).
    Dual,
    /// The laser pose fed straight into the PD: oscillates with dead time (kept to show why).
    Simple,
}

/// `[control]`: the PD gains of thesis §8 and the dual loop's correction.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Dual or simple loop.
    pub mode: ControlMode,
    /// P on the distance error (thesis P_v = 3).
    pub kp_v: f64,
    /// D on the distance error (thesis D_v = 7).
    pub kd_v: f64,
    /// P on the heading error (thesis P_ω = 1).
    pub kp_omega: f64,
    /// D on the heading error (thesis D_ω = 7).
    pub kd_omega: f64,
    /// P gain of the correction loop, 1/s: fraction of the laser − model error fed per second into
    /// the integrated v, ω.
    pub correction_gain: f64,
    /// The heading set point aims at the path point this far ahead of the set point (m), so that
    /// θ_set (thesis §8, heading towards the set point) stays defined when the model sits on it.
    pub heading_lookahead_m: f64,
    /// Time constant of the first-order filter on the PD's derivative terms (s); the thesis's
    /// D gains on an unfiltered 1 kHz difference would make the discrete loop unstable.
    pub derivative_filter_s: f64,
    /// Seconds of model poses kept for the dead-time compensation (thesis §8; ≥ 2 s).
    pub model_history_s: f64,
    /// Integrate measured wheel speeds from `sim/encoder` instead of the commanded v, ω when
    /// counts are fresh (thesis §3: optional, the real encoders were unusable).
    pub use_encoders: bool,
}

/// `[limits]`: thesis §8 (v_max 22.5 mm/s, a_max = v_max/2, ω_max = 2 v_max/B1, α_max = ω_max/2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Forward speed (m/s).
    pub v_max_mps: f64,
    /// Forward acceleration (m/s²).
    pub a_max_mps2: f64,
    /// Yaw rate (rad/s).
    pub omega_max_radps: f64,
    /// Yaw acceleration (rad/s²).
    pub alpha_max_radps2: f64,
    /// Speed of either wheel (m/s).
    pub wheel_speed_max_mps: f64,
}

/// `[run]`: the phases of a run, thesis §8.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Turn rate while aligning to θ_begin (thesis 0.04 rad/s).
    pub align_rate_radps: f64,
    /// Aligned when within this of θ_begin (thesis 5°).
    pub align_tolerance_rad: f64,
    /// Turn rate of the final turn to θ_end (thesis 0.05 rad/s).
    pub final_turn_rate_radps: f64,
    /// Done when within this of θ_end (thesis 1°).
    pub final_tolerance_rad: f64,
    /// At the goal when the model is this close to it (thesis 2 cells = 0.02 m).
    pub goal_tolerance_m: f64,
    /// The set point holds when it is this far ahead of the model (thesis "hold").
    pub hold_distance_m: f64,
}

/// `[safety]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Fault when perception's heartbeat is older than this (s).
    pub heartbeat_timeout_s: f64,
    /// Stop when no pose fix arrived for this long while driving (s).
    pub pose_fix_timeout_s: f64,
    /// Pose fixes farther than this from the model are rejected as outliers (m).
    pub max_fix_jump_m: f64,
    /// After `pose_fix_timeout_s` without a fix, a robot following its path goes on by dead
    /// reckoning until it has driven this far since the last fix, then stops (m; 0: stop at
    /// the timeout). Where the laser sees too little to match (issue 18).
    #[serde(default)]
    pub dead_reckoning_max_m: f64,
    /// Speed factor (0…1] on the trajectory and the commanded speeds while dead reckoning.
    #[serde(default = "default_dead_reckoning_speed_factor")]
    pub dead_reckoning_speed_factor: f64,
    /// Moving needs a too-close verdict about a scan at most this old (s; above the scan
    /// period): older, the robot stands (Blocked, reason `blind`; in Manual: Waiting) until a
    /// fresh one comes. Perception re-sends its last verdict as the heartbeat when no scan
    /// comes, so the heartbeat alone does not show that the robot still sees.
    #[serde(default = "default_verdict_max_age_s")]
    pub verdict_max_age_s: f64,
}

fn default_verdict_max_age_s() -> f64 {
    0.3
}

fn default_dead_reckoning_speed_factor() -> f64 {
    0.5
}

/// `[manual]`: driving by hand with teleop commands (issue 12).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manual {
    /// Deadman: without a teleop command for this long, Manual ends (neutral, back to
    /// Waiting with reason DEADMAN) (s).
    pub deadman_s: f64,
}

/// `[realtime]`: design.md "Real-time rules".
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Realtime {
    /// SCHED_FIFO priority, 1…99.
    pub priority: i32,
    /// Core to pin the loop to.
    pub core: usize,
    /// `mlockall` and pre-fault the stack.
    pub lock_memory: bool,
    /// Hold `/dev/cpu_dma_latency` at 0 while running.
    pub cpu_dma_latency: bool,
    /// The cycle's wake spin (µs, 0 = off): it sleeps until this long before each deadline and
    /// busy-waits on CLOCK_MONOTONIC for the rest, so it starts within a few µs of the deadline
    /// although the VM's timer wakes it tens of µs late (issue #17). Costs this much of the
    /// cycle's core per period.
    #[serde(default)]
    pub wake_spin_us: u64,
    /// Core to pin the relay thread to; absent: the cycle's `core`. On a 2-core robot the other
    /// core, with perception pinned to the cycle's (`[threads] cores` of perception.toml): then
    /// a fix published just before a deadline is pushed by a core that is not busy with the
    /// cycle's timer, and the scan poll spins where perception is not (issue #17).
    #[serde(default)]
    pub relay_core: Option<usize>,
    /// Core of the backup relay (absent: none; `rt-loop/src/relay_backup.rs`): a second relay
    /// thread for pose fixes and safety verdicts only, SCHED_FIFO at `priority` − 20 (below the
    /// cycle, above perception), woken by `robot/rt_wake` and never spinning. On the cycle's core,
    /// where perception is pinned, perception's notify makes it preempt perception at once, so it
    /// does not depend on the main relay's core being scheduled by the hypervisor (issue #17).
    #[serde(default)]
    pub backup_relay_core: Option<usize>,
    /// The longest scan poll (µs): the relay spins for a scan's fix and verdict at most this
    /// long after perception's scan-started event (rt-loop/src/relay_poll.rs).
    #[serde(default = "default_scan_poll_cap_us")]
    pub scan_poll_cap_us: u64,
    /// The least time between the starts of two scan polls (µs): a notifier that never stops
    /// costs the relay's core at most cap / gap under SCHED_FIFO.
    #[serde(default = "default_scan_poll_gap_us")]
    pub scan_poll_gap_us: u64,
}

fn default_scan_poll_cap_us() -> u64 {
    5_000
}

fn default_scan_poll_gap_us() -> u64 {
    20_000
}

/// Motor backend names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotorBackend {
    /// Publish duties on `sim/motor`.
    Sim,
    /// Linux PWM sysfs.
    PwmSysfs,
    /// Discard (timing runs).
    Null,
}

/// `[motor]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Which backend.
    pub backend: MotorBackend,
    /// Linux PWM settings (used by `pwm-sysfs`).
    pub pwm: PwmSysfs,
}

/// `[motor.pwm]`: Linux PWM sysfs (`/sys/class/pwm/pwmchipN/pwmM/…`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PwmSysfs {
    /// The sysfs PWM class directory (a temp dir in tests).
    pub sysfs_root: PathBuf,
    /// pwmchip number.
    pub chip: u32,
    /// Channel of the left motor.
    pub left_channel: u32,
    /// Channel of the right motor.
    pub right_channel: u32,
    /// PWM period (ns).
    pub period_ns: u64,
    /// Invert polarity.
    pub inverted: bool,
}

impl Validate for RtLoopConfig {
    fn validate(&self, _base_dir: &Path, p: &mut Problems) {
        p.in_range("cycle.rate_hz", self.cycle.rate_hz, 1.0, 10_000.0);
        let c = &self.control;
        for (key, value) in [
            ("control.kp_v", c.kp_v),
            ("control.kd_v", c.kd_v),
            ("control.kp_omega", c.kp_omega),
            ("control.kd_omega", c.kd_omega),
            ("control.correction_gain", c.correction_gain),
        ] {
            p.non_negative(key, value);
        }
        p.positive("control.heading_lookahead_m", c.heading_lookahead_m);
        p.in_range("control.derivative_filter_s", c.derivative_filter_s, 1e-4, 10.0);
        p.in_range("control.model_history_s", c.model_history_s, 2.0, 60.0);
        let l = &self.limits;
        p.positive("limits.v_max_mps", l.v_max_mps);
        p.positive("limits.a_max_mps2", l.a_max_mps2);
        p.positive("limits.omega_max_radps", l.omega_max_radps);
        p.positive("limits.alpha_max_radps2", l.alpha_max_radps2);
        p.positive("limits.wheel_speed_max_mps", l.wheel_speed_max_mps);
        if l.wheel_speed_max_mps < l.v_max_mps {
            p.push(
                "limits.wheel_speed_max_mps",
                format!("{} m/s is below v_max_mps {} m/s: the robot could never reach v_max", l.wheel_speed_max_mps, l.v_max_mps),
            );
        }
        let r = &self.run;
        p.positive("run.align_rate_radps", r.align_rate_radps);
        p.in_range("run.align_tolerance_rad", r.align_tolerance_rad, 1e-6, 1.0);
        p.positive("run.final_turn_rate_radps", r.final_turn_rate_radps);
        p.in_range("run.final_tolerance_rad", r.final_tolerance_rad, 1e-6, 1.0);
        p.positive("run.goal_tolerance_m", r.goal_tolerance_m);
        p.positive("run.hold_distance_m", r.hold_distance_m);
        if r.align_rate_radps > l.omega_max_radps {
            p.push("run.align_rate_radps", format!("{} rad/s exceeds limits.omega_max_radps {}", r.align_rate_radps, l.omega_max_radps));
        }
        if r.final_turn_rate_radps > l.omega_max_radps {
            p.push("run.final_turn_rate_radps", format!("{} rad/s exceeds limits.omega_max_radps {}", r.final_turn_rate_radps, l.omega_max_radps));
        }
        let s = &self.safety;
        p.positive("safety.heartbeat_timeout_s", s.heartbeat_timeout_s);
        p.positive("safety.pose_fix_timeout_s", s.pose_fix_timeout_s);
        p.positive("safety.max_fix_jump_m", s.max_fix_jump_m);
        p.non_negative("safety.dead_reckoning_max_m", s.dead_reckoning_max_m);
        p.in_range("safety.dead_reckoning_speed_factor", s.dead_reckoning_speed_factor, 0.05, 1.0);
        p.positive("safety.verdict_max_age_s", s.verdict_max_age_s);
        // Longer than a second of driving blind is not a deadman any more.
        p.in_range("manual.deadman_s", self.manual.deadman_s, 0.01, 1.0);
        let rt = &self.realtime;
        // Over a fifth of the period the spin takes more of the core than the cycle's timer
        // latency could ever need (p99 60–110 µs on the VM, issue #17).
        if rt.wake_spin_us.saturating_mul(5_000) > (1e9 / self.cycle.rate_hz.max(1.0)) as u64 {
            p.push("realtime.wake_spin_us", format!("must be 0 (off) or at most a fifth of the cycle period ({:.0} µs), got {}", 2e5 / self.cycle.rate_hz.max(1.0), rt.wake_spin_us));
        }
        // Under 100 µs the poll ends before a scan's outputs could come; over 20 ms (a fifth of
        // a lidar period) it is no longer a poll for one scan.
        if !(100..=20_000).contains(&rt.scan_poll_cap_us) {
            p.push("realtime.scan_poll_cap_us", format!("must be in 100…20000 µs, got {}", rt.scan_poll_cap_us));
        }
        // At most a quarter of the relay's core spent spinning, whatever the notifier does.
        if rt.scan_poll_gap_us < 4 * rt.scan_poll_cap_us || rt.scan_poll_gap_us > 1_000_000 {
            p.push(
                "realtime.scan_poll_gap_us",
                format!("must be ≥ 4 × scan_poll_cap_us ({} µs) and ≤ 1000000 µs, got {}", 4 * rt.scan_poll_cap_us, rt.scan_poll_gap_us),
            );
        }
        if rt.relay_core.is_some_and(|c| c >= 1024) {
            p.push("realtime.relay_core", format!("must be a CPU number below 1024, got {:?}", rt.relay_core));
        }
        if let Some(b) = rt.backup_relay_core {
            let main = rt.relay_core.unwrap_or(rt.core);
            if b >= 1024 {
                p.push("realtime.backup_relay_core", format!("must be a CPU number below 1024, got {b}"));
            } else if b == main {
                // The main relay there already runs above everything but the cycle: a second
                // one on its core takes nothing sooner.
                p.push("realtime.backup_relay_core", format!("must differ from the main relay's core (`relay_core`, else `core`) {main}, got {b}"));
            }
        }
        if rt.core >= 1024 {
            p.push("realtime.core", format!("must be a CPU number below 1024, got {}", rt.core));
        }
        if !(1..=99).contains(&self.realtime.priority) {
            p.push("realtime.priority", format!("must be in 1…99 (SCHED_FIFO), got {}", self.realtime.priority));
        }
        let pwm = &self.motor.pwm;
        if pwm.period_ns == 0 {
            p.push("motor.pwm.period_ns", "must be > 0");
        }
        if pwm.left_channel == pwm.right_channel {
            p.push("motor.pwm.right_channel", "left and right motors cannot share a PWM channel");
        }
    }
}

impl RtLoopConfig {
    /// Checks the limits against the robot: the wheel-speed limit must be reachable by the motors
    /// (duty 0 gives n_max, thesis §2). Returns the reason when it is not.
    pub fn check_against_robot(&self, robot: &RobotConfig) -> Result<(), String> {
        let max = robot.drive.max_wheel_speed_mps();
        if self.limits.wheel_speed_max_mps > max * (1.0 + 1e-9) {
            return Err(format!(
                "limits.wheel_speed_max_mps {} m/s exceeds what the motors can do ({max:.4} m/s at n_max {} rpm)",
                self.limits.wheel_speed_max_mps, robot.drive.motor_max_rpm
            ));
        }
        Ok(())
    }
}
