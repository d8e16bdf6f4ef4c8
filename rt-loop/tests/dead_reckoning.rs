//! Bounded dead reckoning (issue 18): when pose fixes stop while the robot follows its path, it
//! goes on by the model, slowed and flagged, for `[safety] dead_reckoning_max_m`, and only then
//! faults POSE_FIX_LOST. Simulated time, the real controller and the shipped config.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use rt_loop::{Controller, Output};
use shared_types::channels::status::{reason, status_flags};
use shared_types::channels::{Command, CommandKind, PathPoint, PoseFix, Safety, TimedPath};
use shared_types::config::{self, repo_configs_dir, RobotConfig, RtLoopConfig};
use shared_types::{Pose2, RunState, Stamp};

const DT: f64 = 0.001;

fn configs() -> (RtLoopConfig, RobotConfig) {
    (config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap(), config::load(&repo_configs_dir().join("robot.toml")).unwrap())
}

/// A straight path along +x, 4 m, at 0.02 m/s (about `v_max`).
fn path() -> Box<TimedPath> {
    let mut p = Box::new(TimedPath::EMPTY);
    p.plan_id = 1;
    p.len = 401;
    for i in 0..401 {
        p.points[i] = PathPoint { x: 0.01 * i as f64, y: 0.0, t: 0.5 * i as f64 };
    }
    p.goal = Pose2::new(4.0, 0.0, 0.0);
    p
}

struct Rig {
    c: Controller,
    now: Stamp,
    max_m: f64,
    factor: f64,
    v_max: f64,
    timeout_cycles: u64,
}

impl Rig {
    fn following(max_m: f64) -> Rig {
        let (mut cfg, robot) = configs();
        cfg.safety.dead_reckoning_max_m = max_m;
        let factor = cfg.safety.dead_reckoning_speed_factor;
        assert!(factor < 1.0, "the shipped config slows dead reckoning");
        let timeout_cycles = (cfg.safety.pose_fix_timeout_s / DT) as u64;
        let mut r = Rig { c: Controller::new(&cfg, &robot, Pose2::default()), now: Stamp::from_secs_f64(100.0), max_m, factor, v_max: cfg.limits.v_max_mps, timeout_cycles };
        r.c.path(r.now, &path());
        r.heartbeat();
        r.c.command(r.now, &Command { stamp: r.now, seq: 1, kind: CommandKind::Start as u32, ..Default::default() });
        for k in 0..5000 {
            r.cycle(k, true);
        }
        assert_eq!(r.c.state(), RunState::Following);
        r
    }
    fn heartbeat(&mut self) {
        let now = self.now;
        self.c.safety(now, &Safety { scan_stamp: now, publish_stamp: now, nearest_m: 0.5, ..Default::default() });
    }
    /// One cycle; heartbeats every 100 ms, and fixes at the model pose every 100 ms when `fixes`.
    fn cycle(&mut self, k: u64, fixes: bool) -> Output {
        if k.is_multiple_of(100) {
            self.heartbeat();
            if fixes {
                let now = self.now;
                let pose = self.c.model_pose_at(now.add_secs_f64(-0.05)).unwrap_or(self.c.model_pose());
                self.c.pose_fix(now, &PoseFix { scan_stamp: now.add_secs_f64(-0.05), publish_stamp: now, pose_in_map: pose, rms_m: 0.01, inlier_ratio: 0.9, seq: 1, ..Default::default() });
            }
        }
        self.now = self.now.add_nanos(1_000_000);
        self.c.step(self.now, DT)
    }
}

#[test]
fn fixes_stop_then_slowed_flagged_and_fault_only_after_the_distance() {
    let mut r = Rig::following(0.3);
    assert_eq!(r.c.status_flags(), 0, "with fixes there is no dead reckoning");
    let v_fixed = r.c.output().v;
    assert!(v_fixed > r.v_max * r.factor * 1.5, "with fixes it drives at about v_max: {v_fixed}");
    let start = r.c.model_pose();
    let (mut flagged_at, mut slowest_flagged_v, mut k) = (None, f64::INFINITY, 0u64);
    while r.c.state() != RunState::Fault && k < 120_000 {
        let out = r.cycle(k, false);
        if r.c.status_flags() & status_flags::DEAD_RECKONING != 0 {
            flagged_at.get_or_insert(k);
            // Past the limiter's ramp, the flagged robot drives slower than with fixes.
            if k > flagged_at.unwrap_or(k) + 2000 {
                slowest_flagged_v = slowest_flagged_v.min(v_fixed - out.v);
                assert!(out.v <= r.v_max * r.factor + 1e-9, "cycle {k}: v {} not slowed (with fixes {v_fixed})", out.v);
            }
        }
        k += 1;
    }
    let flagged_at = flagged_at.expect("dead reckoning was flagged");
    assert!(flagged_at + 100 >= r.timeout_cycles, "flagged only after the pose-fix timeout, at cycle {flagged_at}");
    assert!(slowest_flagged_v.is_finite(), "drove flagged for more than the ramp");
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::POSE_FIX_LOST), "faults at the end of the distance");
    assert!(is_neutral(r.c.output()));
    assert_eq!(r.c.status_flags(), 0, "a fault is not dead reckoning");
    let driven = r.c.model_pose().distance_to(&start);
    assert!(driven >= r.max_m - 0.02 && driven < r.max_m + 0.05, "drove {driven:.3} m without fixes, bound {} m", r.max_m);
    assert!(r.c.since_fix_m() >= r.max_m);
}

#[test]
fn a_fix_ends_dead_reckoning_at_full_speed() {
    let mut r = Rig::following(0.3);
    let mut k = 0;
    while r.c.status_flags() == 0 && k < r.timeout_cycles + 1000 {
        r.cycle(k, false);
        k += 1;
    }
    assert_ne!(r.c.status_flags(), 0, "dead reckoning began");
    for j in 0..3000 {
        r.cycle(j, true);
    }
    assert_eq!(r.c.status_flags(), 0);
    assert_eq!(r.c.state(), RunState::Following);
    assert!(r.c.since_fix_m() < 0.05, "the distance counts from the newest fix: {}", r.c.since_fix_m());
}

#[test]
fn zero_distance_faults_at_the_timeout_as_before() {
    let mut r = Rig::following(0.0);
    for k in 0..r.timeout_cycles + 200 {
        r.cycle(k, false);
        assert_eq!(r.c.status_flags(), 0);
    }
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Fault, reason::POSE_FIX_LOST));
}

fn is_neutral(out: Output) -> bool {
    out.duty_left == 0.5 && out.duty_right == 0.5
}

/// Blind (soak seed 1 run 1): perception re-sent one scan's "clear" as its heartbeat, with fresh
/// publish stamps, while the robot drove on. Moving needs a verdict about a recent scan: the
/// robot stands within `verdict_max_age_s` (no dead reckoning while blind), and a fresh verdict
/// resumes the run.
#[test]
fn an_old_scans_verdict_resent_as_heartbeat_stands_the_robot() {
    let mut r = Rig::following(1.0);
    let (cfg, _) = configs();
    let old_scan = r.now;
    let blind_since = r.now;
    let mut k = 0u64;
    while r.c.state() == RunState::Following && k < 2000 {
        if k.is_multiple_of(50) {
            let now = r.now;
            r.c.safety(now, &Safety { scan_stamp: old_scan, publish_stamp: now, nearest_m: 0.5, ..Default::default() });
        }
        r.now = r.now.add_nanos(1_000_000);
        r.c.step(r.now, DT);
        k += 1;
    }
    let after = r.now.secs_since(blind_since);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::BLIND), "after {after:.3} s of one old verdict");
    assert!(after <= cfg.safety.verdict_max_age_s + 0.002, "stood after {after:.3} s");
    assert!(is_neutral(r.c.output()), "neutral in the cycle it went blind");
    assert_eq!(r.c.status_flags(), 0, "blind is not dead reckoning");
    // Old "clear" heartbeats keep it standing; a fresh verdict resumes the phase.
    for _ in 0..500 {
        let now = r.now;
        r.c.safety(now, &Safety { scan_stamp: old_scan, publish_stamp: now, nearest_m: 0.5, ..Default::default() });
        r.now = r.now.add_nanos(1_000_000);
        assert!(is_neutral(r.c.step(r.now, DT)));
    }
    assert_eq!(r.c.state(), RunState::Blocked);
    // A verdict stamped far in the future does not count as fresh.
    let now = r.now;
    r.c.safety(now, &Safety { scan_stamp: now.add_secs_f64(3600.0), publish_stamp: now, nearest_m: 0.5, ..Default::default() });
    r.now = r.now.add_nanos(1_000_000);
    assert!(is_neutral(r.c.step(r.now, DT)));
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Blocked, reason::BLIND));
    r.heartbeat();
    r.now = r.now.add_nanos(1_000_000);
    r.c.step(r.now, DT);
    assert_eq!((r.c.state(), r.c.reason()), (RunState::Following, reason::NONE));
}
