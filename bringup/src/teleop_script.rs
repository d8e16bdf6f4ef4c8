//! `robot teleop --script FILE` (issue 12): a scripted drive that survives interruptions.
//!
//! A script says what to command when (`t v w`), and its route is only right if rt-loop drives
//! every second of it: rt-loop ramps from rest with the configured limits (thesis §8 a_max,
//! α_max: 1.8 s to 0.2 m/s in configs/fast, 17 cm and 17° of motion), and any stop in between —
//! the deadman when this driver was starved, a `blind` stand when perception's verdicts were
//! late, a fault when its heartbeat was — would otherwise cut that much from the segment it hit,
//! and the rest of the route would be driven from the wrong place (issue 12: an e2e drive that
//! stood after a stop in the first turn, drove its first leg 25° off and hit the pillar).
//!
//! So the script's clock ([`ScriptClock`]) starts when rt-loop enters Manual, and after an
//! interruption it advances only as fast as rt-loop actually commands the script's motion
//! (`robot/odometry`'s v, ω: the limiter's output), until rt-loop drives at the script's speed
//! again. A fault ends the drive with an error naming it; only with `--reset-heartbeat-faults` is
//! a fault for a lost heartbeat reset once perception beats again (a scripted drive on a loaded
//! machine, where perception was starved, not broken; never the default: a fault stops a drive
//! until a person decides). Every interruption is logged and counted in the
//! closing line.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::status::reason;
use shared_types::channels::{CommandKind, Odometry, Status};
use shared_types::{Pose2, RunState, Stamp};

use crate::link::{drain, latest, Link};
use crate::teleop::{script_speed, ScriptStep};

/// Metres per radian when comparing a turn with a drive (about half the wheel track): the
/// ratio below weighs v and ω·B alike.
const TURN_RADIUS_M: f64 = 0.2;
/// rt-loop drives at the script's speed again once its command reaches this share of it.
const CAUGHT_UP: f64 = 0.995;
/// Gaps between odometry samples above this are not counted as driven time (rt-loop was not
/// cycling, or samples were lost).
const MAX_SAMPLE_GAP_S: f64 = 0.05;
/// Heartbeats to see after a heartbeat fault before resetting it.
const BEATS_BEFORE_RESET: u32 = 3;
/// In a heartbeat fault with no heartbeat for this long, perception is gone, not starved: the
/// drive ends with an error. (However many times it was starved before: on a loaded machine a
/// drive was starved 21 times and, resumed each time, still drove its route.)
const SILENT_S: f64 = 10.0;

/// One `robot/odometry` sample as the clock needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driven {
    /// The cycle's stamp (s, monotonic).
    pub stamp_s: f64,
    /// rt-loop's commanded forward speed after its limits (m/s).
    pub v: f64,
    /// rt-loop's commanded yaw rate after its limits (rad/s).
    pub omega: f64,
    /// Whether rt-loop was in Manual.
    pub manual: bool,
}

/// The script's time, advanced by what rt-loop actually drove (module docs).
#[derive(Debug, Clone, Default)]
pub struct ScriptClock {
    /// Seconds of script driven so far.
    pub t: f64,
    started: bool,
    recovering: bool,
    last_stamp_s: Option<f64>,
    /// Times rt-loop left Manual while the script was running.
    pub interruptions: u32,
}

/// How much of the asked (v, ω) rt-loop commanded, 0…1.
fn share(v: f64, omega: f64, asked: (f64, f64)) -> f64 {
    let (av, aw) = (asked.0, asked.1 * TURN_RADIUS_M);
    let norm = av * av + aw * aw;
    if norm <= 0.0 {
        return 1.0;
    }
    ((v * av + omega * TURN_RADIUS_M * aw) / norm).clamp(0.0, 1.0)
}

impl ScriptClock {
    /// Advances over one tick of `wall_dt` seconds in which the script asked for `asked` and
    /// rt-loop cycled `samples` (oldest first). Returns true when rt-loop left Manual in it.
    pub fn advance(&mut self, wall_dt: f64, samples: &[Driven], asked: (f64, f64)) -> bool {
        let mut left = false;
        let mut driven = 0.0;
        for s in samples {
            let dt = self.last_stamp_s.map_or(0.0, |last| s.stamp_s - last);
            self.last_stamp_s = Some(s.stamp_s);
            if !self.started {
                // The script begins when its first command has put rt-loop into Manual.
                self.started = s.manual;
                continue;
            }
            if !s.manual {
                left |= !self.recovering;
                self.recovering = true;
                continue;
            }
            let k = share(s.v, s.omega, asked);
            if (0.0..=MAX_SAMPLE_GAP_S).contains(&dt) {
                driven += dt * k;
            }
            if self.recovering && k >= CAUGHT_UP {
                self.recovering = false;
            }
        }
        self.interruptions += u32::from(left);
        if !self.started {
            return false;
        }
        let moving = asked != (0.0, 0.0);
        if !moving {
            // A pause stands whatever happens; nothing is owed to it.
            self.recovering = false;
            self.t += wall_dt;
        } else if self.recovering || left {
            self.t += driven.min(wall_dt.max(0.0) + MAX_SAMPLE_GAP_S);
        } else {
            self.t += wall_dt;
        }
        left
    }
}

/// Drives `steps` at one teleop command per `period`; see the module docs.
pub fn drive_script(link: &mut Link, prefix: &str, steps: &[ScriptStep], period: Duration, reset_heartbeat_faults: bool) -> Result<()> {
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().context("cannot create the iceoryx2 node")?;
    let odometry = open::<_, Odometry>(&node, prefix)?.subscriber_builder().create().context("robot/odometry")?;
    let start = Instant::now();
    let (mut next, mut last) = (start, start);
    let mut clock = ScriptClock::default();
    let mut samples = Vec::new();
    let (mut sent, mut resets, mut beats) = (0u64, 0u32, 0u32);
    let mut status = None;
    let mut silent_since: Option<Instant> = None;
    let mut why: BTreeMap<&'static str, u32> = BTreeMap::new();
    let mut asked = script_speed(steps, 0.0).unwrap_or((0.0, 0.0));
    loop {
        let now = Instant::now();
        samples.clear();
        drain(&odometry, |o| {
            samples.push(Driven { stamp_s: o.stamp.as_secs_f64(), v: o.v, omega: o.omega, manual: o.run_state == RunState::Manual as u8 })
        })?;
        if let Some(s) = latest(&link.status)? {
            status = Some(s);
        }
        // Heartbeats published after the newest status (for a fault: after rt-loop saw it).
        let since = status.map_or(Stamp::ZERO, |s: Status| s.stamp);
        let mut fresh = 0u32;
        drain(&link.safety, |h| fresh += u32::from(h.publish_stamp > since))?;
        if clock.advance(now.duration_since(last).as_secs_f64(), &samples, asked) {
            let code = status.map_or(reason::NONE, |s| s.reason);
            *why.entry(reason::name(code)).or_default() += 1;
            tracing::warn!("rt-loop left Manual at script t = {:.2} s ({}); the script resumes where it was", clock.t, reason::name(code));
        }
        last = now;
        let Some(speed) = script_speed(steps, clock.t) else { break };
        asked = speed;
        match status {
            Some(s) if s.run_state == RunState::Fault as u8 => {
                if s.reason != reason::HEARTBEAT_LOST || !reset_heartbeat_faults {
                    bail!("rt-loop faulted ({}) at script t = {:.2} s: the drive cannot go on", reason::name(s.reason), clock.t);
                }
                // Perception was starved, not broken: once it beats again, reset and go on.
                beats += fresh;
                let silent = *silent_since.get_or_insert(now);
                if fresh > 0 {
                    silent_since = Some(now);
                } else if now.duration_since(silent).as_secs_f64() > SILENT_S {
                    bail!("rt-loop faulted (heartbeat_lost) at script t = {:.2} s and perception has not beaten for {SILENT_S} s: it is gone, the drive stops", clock.t);
                }
                if beats >= BEATS_BEFORE_RESET {
                    resets += 1;
                    tracing::warn!("rt-loop faulted (heartbeat_lost) at script t = {:.2} s; perception beats again: reset", clock.t);
                    link.send(CommandKind::Reset, Pose2::default())?;
                    beats = 0;
                }
            }
            _ => {
                beats = 0;
                silent_since = None;
                link.send_teleop(speed.0, speed.1)?;
                sent += 1;
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let state = latest(&link.status)?.and_then(|s| RunState::from_u8(s.run_state)).map_or("?", RunState::name);
    let reasons: Vec<String> = why.iter().map(|(k, n)| format!("{k} {n}")).collect();
    println!(
        "teleop script done: {sent} commands in {:.1} s; rt-loop state {state}; {} interruption(s) resumed{}, {resets} fault reset(s)",
        start.elapsed().as_secs_f64(),
        clock.interruptions,
        if reasons.is_empty() { String::new() } else { format!(" ({})", reasons.join(", ")) },
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Odometry at 1 kHz from `t0` for `n` cycles, rt-loop commanding `v` (ramping by `a` per s
    /// from `v0`) in state `manual`.
    fn cycles(t0: f64, n: usize, v0: f64, a: f64, vmax: f64, manual: bool) -> Vec<Driven> {
        (0..n).map(|i| Driven { stamp_s: t0 + i as f64 * 1e-3, v: (v0 + a * i as f64 * 1e-3).min(vmax), omega: 0.0, manual }).collect()
    }

    #[test]
    fn the_clock_starts_with_manual_and_runs_at_wall_time_undisturbed() {
        let mut c = ScriptClock::default();
        assert!(!c.advance(0.05, &cycles(0.0, 50, 0.0, 0.0, 0.0, false), (0.2, 0.0)));
        assert_eq!(c.t, 0.0, "rt-loop not in Manual yet: the script has not begun");
        // Ramping up (nominal, the script's timing includes it): wall time.
        c.advance(0.05, &cycles(0.05, 50, 0.0, 0.1125, 0.2, true), (0.2, 0.0));
        c.advance(0.05, &cycles(0.10, 50, 0.006, 0.1125, 0.2, true), (0.2, 0.0));
        assert!((c.t - 0.1).abs() < 1e-12, "{}", c.t);
        assert_eq!(c.interruptions, 0);
    }

    #[test]
    fn an_interruption_stops_the_clock_and_the_ramp_after_it_is_owed() {
        let mut c = ScriptClock::default();
        c.advance(0.0, &cycles(0.0, 1, 0.2, 0.0, 0.2, true), (0.2, 0.0));
        // 1 s at full speed.
        for k in 0..20 {
            c.advance(0.05, &cycles(0.001 + k as f64 * 0.05, 50, 0.2, 0.0, 0.2, true), (0.2, 0.0));
        }
        let before = c.t;
        assert!((before - 1.0).abs() < 1e-9, "{before}");
        // The driver starved 0.6 s: 0.3 s still driven, then the deadman, 0.3 s standing.
        let mut starved = cycles(1.001, 300, 0.2, 0.0, 0.2, true);
        starved.extend(cycles(1.301, 300, 0.0, 0.0, 0.0, false));
        assert!(c.advance(0.6, &starved, (0.2, 0.0)), "rt-loop left Manual");
        assert!((c.t - before - 0.3).abs() < 0.002, "only the driven 0.3 s count: {}", c.t - before);
        // Back in Manual, ramping from rest at 0.1125 m/s² for 1.78 s: the clock advances by
        // the distance driven over the script's speed, so the segment gets its full length.
        let mut distance = 0.0;
        let t_resume = c.t;
        for k in 0..40 {
            let s = cycles(1.601 + k as f64 * 0.05, 50, (k as f64 * 0.05 * 0.1125).min(0.2), 0.1125, 0.2, true);
            distance += s.iter().map(|d| d.v * 1e-3).sum::<f64>();
            c.advance(0.05, &s, (0.2, 0.0));
        }
        assert!(((c.t - t_resume) - distance / 0.2).abs() < 0.01, "clock {} vs driven {}", c.t - t_resume, distance / 0.2);
        // Caught up: wall time again.
        let t = c.t;
        c.advance(0.05, &cycles(3.601, 50, 0.2, 0.0, 0.2, true), (0.2, 0.0));
        assert!((c.t - t - 0.05).abs() < 1e-12);
        assert_eq!(c.interruptions, 1);
    }

    #[test]
    fn pauses_run_at_wall_time_and_turns_count_by_yaw_rate() {
        let mut c = ScriptClock::default();
        c.advance(0.0, &cycles(0.0, 1, 0.0, 0.0, 0.0, true), (0.0, 0.6));
        c.advance(0.05, &cycles(0.001, 50, 0.0, 0.0, 0.0, false), (0.0, 0.0));
        assert!((c.t - 0.05).abs() < 1e-12, "a pause is a pause, stopped or not");
        let turning: Vec<Driven> = (0..50).map(|i| Driven { stamp_s: 0.051 + i as f64 * 1e-3, v: 0.0, omega: 0.3, manual: true }).collect();
        let mut c = ScriptClock::default();
        c.advance(0.0, &cycles(0.0, 1, 0.0, 0.0, 0.0, true), (0.0, 0.6));
        c.advance(0.05, &cycles(0.001, 50, 0.0, 0.0, 0.0, false), (0.0, 0.6));
        c.advance(0.05, &turning, (0.0, 0.6));
        assert!((c.t - 0.025).abs() < 0.002, "half the yaw rate: half the time: {}", c.t);
    }
}
