//! End-to-end scenarios (issue: bring-up, tests 2–6): the real `robot run` with the real
//! processes at 10× the thesis's limits, watched live over iceoryx2 by the test itself.
//! One run at a time: they share two cores and rt-loop's real-time core.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use shared_types::channels::safety::{flags, NoPathReason};
use shared_types::channels::MotorDuties;
use shared_types::{RunState, Stamp};
use system_tests::observe::{Observer, Seen};
use system_tests::{bin, repo, unique_prefix};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

struct Run {
    summary: serde_json::Value,
    seen: Seen,
    stderr: String,
    success: bool,
}

fn spawn_robot(scenario: &str, prefix: &str) -> Child {
    for name in ["sim", "perception", "rt-loop"] {
        bin(name);
    }
    Command::new(bin("robot"))
        .current_dir(repo())
        .args(["run", scenario, "--config-dir", "configs/fast", "--timeout", "200", "--prefix", prefix, "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn robot run")
}

/// Runs `scenario`, calling `during` every 20 ms with the observer until it returns false.
fn run(scenario: &str, tag: &str, mut during: impl FnMut(&Observer, &str, Instant) -> bool) -> Run {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = unique_prefix(tag);
    let observer = Observer::start(&prefix);
    let mut child = spawn_robot(scenario, &prefix);
    let started = Instant::now();
    let mut active = true;
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(420), "robot run {scenario} hung");
        if active {
            active = during(&observer, &prefix, started);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("robot output");
    let seen = observer.finish();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let summary = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    eprintln!("{stderr}\n{summary:#}");
    Run { summary, seen, stderr, success: out.status.success() }
}

/// `robot run`'s verdict: done, the true pose within the goal tolerance, no collision.
fn reached_goal(run: &Run) {
    assert!(run.success, "robot run failed: {}", run.stderr);
    assert_eq!(run.summary["success"], true);
    assert_eq!(run.summary["outcome"], "done");
    assert_eq!(run.summary["collisions"], 0, "collided");
    assert!(run.summary["final_position_error_m"].as_f64().unwrap() <= run.summary["position_tolerance_m"].as_f64().unwrap());
}

/// Nothing went wrong on the way: no fault, and the launcher never had to resume the run.
fn no_faults_or_resumes(run: &Run) {
    assert_eq!(run.summary["faults"], 0, "rt-loop faulted: {}", run.summary["fault_reasons"]);
    assert_eq!(run.summary["resumes"], 0, "the launcher resumed the run: {}", run.summary["resume_reasons"]);
}

fn count(run: &Run, key: &str) -> u64 {
    run.summary[key].as_u64().unwrap_or_else(|| panic!("summary has no count `{key}`: {:#}", run.summary))
}

fn neutral(m: &MotorDuties) -> bool {
    m.duty_left == 0.5 && m.duty_right == 0.5
}

/// Longest time (s) the true robot stood still (|v| < 5 mm/s, |ω| < 0.02 rad/s) between `from`
/// and `to`.
fn longest_standstill(seen: &Seen, from: Stamp, to: Stamp) -> f64 {
    let mut longest = 0.0f64;
    let mut since: Option<Stamp> = None;
    for t in seen.truth.iter().filter(|t| t.stamp >= from && t.stamp <= to) {
        if t.v.abs() < 0.005 && t.omega.abs() < 0.02 {
            let s = *since.get_or_insert(t.stamp);
            longest = longest.max(t.stamp.secs_since(s));
        } else {
            since = None;
        }
    }
    longest
}

/// Test 2: an obstacle appears on the path mid-run.
#[test]
fn obstacle_appearing_on_the_path_is_driven_around() {
    let r = run("configs/scenarios/obstacle_appears.toml", "appear", |_, _, _| false);
    reached_goal(&r);
    no_faults_or_resumes(&r);
    assert!(r.summary["replans"].as_u64().unwrap_or(0) >= 1, "no replan");
    // The box stands at (1.9, 1.8): the first scan whose obstacle points lie there …
    let near_box = |p: &[f32; 2]| (f64::from(p[0]) - 1.9).hypot(f64::from(p[1]) - 1.8) < 0.3;
    let seen_at = r.seen.scans.iter().position(|s| s.obstacles.iter().filter(|p| near_box(p)).count() >= 3).expect("no scan saw the box");
    let first_scan = &r.seen.scans[seen_at];
    // … and the new plan: made while processing that scan or the next one.
    let next_publish = r.seen.scans.get(seen_at + 1).map_or(Stamp::from_nanos(u64::MAX), |s| s.publish_stamp);
    let replan = r.seen.plans.iter().skip(1).find(|p| p.1 >= first_scan.scan_stamp).expect("no plan after the box was seen");
    eprintln!("box seen in scan at {:.3} s, new plan {:.3} s later", first_scan.scan_stamp.as_secs_f64(), replan.1.secs_since(first_scan.publish_stamp));
    assert!(replan.1 <= next_publish, "the new plan came later than one scan after the box was seen");
    // The thesis stopped 15–22 s to replan; this robot drives on: from the scan that saw the box
    // until it arrives, rt-loop never leaves its driving states (no Blocked, Waiting or Fault).
    let to = r.seen.truth.iter().find(|t| t.pose_in_map.distance_to(&shared_types::Pose2::new(2.0, 4.0, 0.0)) < 0.3).map_or(Stamp::from_nanos(u64::MAX), |t| t.stamp);
    let stood = longest_standstill(&r.seen, first_scan.scan_stamp, to);
    eprintln!("longest standstill after the box appeared: {stood:.2} s");
    let stopped = r.seen.status.iter().filter(|s| s.stamp >= first_scan.scan_stamp && s.stamp <= to).find(|s| RunState::from_u8(s.run_state).is_none_or(|st| !st.is_moving()));
    assert!(stopped.is_none(), "rt-loop stopped after the box appeared: {stopped:?}");
}

/// Test 3b: a person walks onto the path ahead and stands there, then leaves. The robot must stop
/// for it on the scan that shows it — because it is inside the stop zone (too close), or because
/// it blocks the only way (no path, thesis Z4), whichever that scan says first — and resume after.
#[test]
fn person_on_the_path_stops_the_robot_until_it_leaves() {
    let r = run("tests/scenarios/person_stop_zone.toml", "person", |_, _, _| false);
    reached_goal(&r);
    no_faults_or_resumes(&r);
    let seen = &r.seen;
    let stopping = |s: &shared_types::channels::Safety| s.too_close || s.flags & flags::NO_PATH != 0;
    // The first stopping verdict that found the robot driving.
    let (verdict, was_driving) = seen
        .safety
        .iter()
        .filter(|s| stopping(s))
        .map(|s| (*s, seen.motor.iter().rev().find(|m| m.stamp < s.publish_stamp).is_some_and(|m| !neutral(m))))
        .find(|(_, driving)| *driving)
        .expect("no verdict ever stopped a driving robot");
    assert!(was_driving);
    let next_verdict = seen.safety.iter().find(|s| s.scan_stamp > verdict.scan_stamp).map_or(Stamp::from_nanos(u64::MAX), |s| s.publish_stamp);
    let stop = seen.motor.iter().find(|m| m.stamp >= verdict.publish_stamp && neutral(m)).expect("no neutral duty after the stopping verdict");
    eprintln!(
        "{}: neutral {:.1} ms after the scan's first step, {:.1} ms after its verdict",
        if verdict.too_close { "too close" } else { "no path" },
        stop.stamp.secs_since(verdict.scan_stamp) * 1e3,
        stop.stamp.secs_since(verdict.publish_stamp) * 1e3
    );
    assert!(stop.stamp < next_verdict, "the duties went neutral only after a later scan");
    assert!(count(&r, "stops") >= 1);
    assert_eq!(count(&r, "too_close_stops") + count(&r, "no_path_stops") + count(&r, "blind_stops"), count(&r, "stops"), "the split does not add up");
    // It resumed: the robot drove again after the last stopping verdict.
    let last = seen.safety.iter().rev().find(|s| stopping(s)).map(|s| s.publish_stamp).unwrap_or_default();
    assert!(seen.truth.iter().any(|t| t.stamp > last && t.v > 0.02), "the robot never drove again");
}

/// Test 3: an obstacle in the stop zone (a person standing just past the goal, where the planner
/// leaves it to the stop logic): duties neutral on the scan that shows it inside the zone, the
/// robot waits and resumes after the person has gone.
#[test]
fn person_in_the_stop_zone_stops_the_driving_robot_on_that_scan() {
    let r = run("tests/scenarios/stop_zone_at_goal.toml", "zone", |_, _, _| false);
    reached_goal(&r);
    no_faults_or_resumes(&r);
    assert!(count(&r, "too_close_stops") >= 1, "no too-close stop counted");
    let seen = &r.seen;
    let first = seen.safety.iter().position(|s| s.too_close).expect("the person never came inside the stop zone");
    let verdict = seen.safety[first];
    let driving = seen.motor.iter().rev().find(|m| m.stamp < verdict.publish_stamp).is_some_and(|m| !neutral(m));
    assert!(driving, "the robot was not driving when the person came inside the stop zone");
    let next_verdict = seen.safety[first + 1..].iter().find(|s| s.scan_stamp > verdict.scan_stamp).map_or(Stamp::from_nanos(u64::MAX), |s| s.publish_stamp);
    let stop = seen.motor.iter().find(|m| m.stamp >= verdict.publish_stamp && neutral(m)).expect("no neutral duty after too close");
    eprintln!(
        "too close: neutral {:.1} ms after the scan's first step ({:.1} ms after the sweep's last step), {:.1} ms after its verdict",
        stop.stamp.secs_since(verdict.scan_stamp) * 1e3,
        stop.stamp.secs_since(verdict.scan_stamp.add_secs_f64(681.0 * 60.0 / (600.0 * 1024.0))) * 1e3,
        stop.stamp.secs_since(verdict.publish_stamp) * 1e3
    );
    assert!(stop.stamp < next_verdict, "the duties went neutral only after a later scan");
    let last = seen.safety.iter().rev().find(|s| s.too_close).map(|s| s.publish_stamp).unwrap_or_default();
    assert!(seen.truth.iter().any(|t| t.stamp > last && (t.v.abs() > 0.005 || t.omega.abs() > 0.05)), "the robot never moved again");
}

/// Test 4: the goal is unreachable for a while (room split).
#[test]
fn unreachable_goal_waits_safely_then_arrives() {
    let r = run("configs/scenarios/goal_unreachable.toml", "split", |_, _, _| false);
    reached_goal(&r);
    no_faults_or_resumes(&r);
    let seen = &r.seen;
    // The longest stretch of scans saying "no path" (the board across the passage) …
    let (mut best, mut run_start) = ((0usize, 0usize), None);
    for (k, v) in seen.safety.iter().enumerate() {
        match (v.flags & flags::NO_PATH != 0, run_start) {
            (true, None) => run_start = Some(k),
            (false, Some(a)) => {
                if k - a > best.1 - best.0 {
                    best = (a, k);
                }
                run_start = None;
            }
            _ => {}
        }
    }
    let (a, b) = best;
    assert!(b - a > 10, "perception reported no path for only {} consecutive messages", b - a);
    // … during which the robot stood (after at most half a second to stop).
    let (from, to) = (seen.safety[a].publish_stamp.add_secs_f64(0.5), seen.safety[b - 1].publish_stamp);
    let during: Vec<_> = seen.truth.iter().filter(|t| t.stamp >= from && t.stamp <= to).collect();
    let moved = during.windows(2).map(|w| w[0].pose_in_map.distance_to(&w[1].pose_in_map)).sum::<f64>();
    eprintln!("no path for {:.1} s; the robot moved {moved:.3} m meanwhile", to.secs_since(from) + 0.5);
    assert!(moved < 0.02, "the robot moved {moved:.3} m while there was no path");
    // Perception said why: the board is an unknown obstacle, and it named where it is.
    let mut reasons: Vec<String> = seen.safety[a..b].iter().filter_map(|s| s.no_path_text()).collect();
    reasons.dedup();
    eprintln!("no path because: {reasons:?}");
    assert!(seen.safety[a..b].iter().all(|s| s.no_path().is_some()), "a no-path verdict without a reason");
    assert!(seen.safety[a..b].iter().any(|s| s.no_path() == Some(NoPathReason::BlockedByObstacles)), "{reasons:?}");
}

fn pid_of(name: &str, prefix: &str) -> Option<i32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let args: Vec<String> = cmdline.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        if args.first().is_some_and(|a| a.ends_with(name)) && args.iter().any(|a| a == prefix) {
            return Some(pid);
        }
    }
    None
}

/// Test 5: perception killed with SIGKILL mid-run, restarted by the launcher.
#[test]
fn perception_killed_mid_run_stops_the_motors_and_the_run_resumes() {
    let mut killed_at: Option<Stamp> = None;
    let r = run("configs/scenarios/thesis_a_to_b.toml", "kill", |obs, prefix, _| {
        let moving = obs.snapshot().truth.last().is_some_and(|t| t.v > 0.05);
        if moving {
            let pid = pid_of("perception", prefix).expect("perception's pid");
            // SAFETY: kill(2) on a pid found above.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            killed_at = Some(Stamp::now());
            return false;
        }
        true
    });
    let killed_at = killed_at.expect("the robot never drove, so perception was not killed");
    reached_goal(&r);
    assert_eq!(r.summary["perception_restarts"], 1);
    eprintln!("resumes: {}, faults: {}", r.summary["resume_reasons"], r.summary["fault_reasons"]);
    let stop = r.seen.motor.iter().find(|m| m.stamp >= killed_at && neutral(m)).expect("no neutral duty after the kill");
    eprintln!("neutral {:.1} ms after SIGKILL", stop.stamp.secs_since(killed_at) * 1e3);
    // Order, not time: neutral before the restarted perception's first verdict, and before the
    // robot drove again.
    let next_verdict = r.seen.safety.iter().find(|s| s.publish_stamp > killed_at).map_or(Stamp::from_nanos(u64::MAX), |s| s.publish_stamp);
    assert!(stop.stamp < next_verdict, "duties went neutral only after the restarted perception spoke");
    let resumed = r.seen.motor.iter().find(|m| m.stamp > stop.stamp && !neutral(m)).map(|m| m.stamp).expect("never drove again");
    assert!(next_verdict <= resumed, "the robot drove again before perception was back");
}

/// Test 6: the lidar unplugged for 2 s (emulator fault).
#[test]
fn lidar_unplugged_for_two_seconds_keeps_safe_and_recovers() {
    let r = run("tests/scenarios/lidar_unplug.toml", "unplug", |_, _, _| false);
    reached_goal(&r);
    let seen = &r.seen;
    let lost = seen.safety.iter().find(|s| s.flags & flags::LIDAR_OK == 0 && s.seq > 5).expect("perception never reported the lidar lost");
    let back = seen.safety.iter().find(|s| s.publish_stamp > lost.publish_stamp && s.flags & flags::LIDAR_OK != 0).expect("the lidar never came back");
    // Blind, the robot may go on on its model only for a bounded time, then stops.
    let blind = back.publish_stamp.secs_since(lost.publish_stamp);
    let driven: f64 = seen.truth.windows(2).filter(|w| w[0].stamp >= lost.publish_stamp && w[1].stamp <= back.publish_stamp).map(|w| w[0].pose_in_map.distance_to(&w[1].pose_in_map)).sum();
    eprintln!("blind for {blind:.2} s, drove {driven:.3} m; resumes {}", r.summary["resume_reasons"]);
    // The unplug really blinded perception: heartbeats without LIDAR_OK between lost and back.
    let blind_beats = seen.safety.iter().filter(|s| s.publish_stamp >= lost.publish_stamp && s.publish_stamp < back.publish_stamp && s.flags & flags::LIDAR_OK == 0).count();
    assert!(blind_beats >= 2, "only {blind_beats} heartbeat(s) said the lidar was lost");
    assert!(driven <= 0.225 * 1.5, "drove {driven:.3} m blind");
    let stopped = seen.motor.iter().any(|m| m.stamp > lost.publish_stamp && m.stamp < back.publish_stamp && neutral(m));
    assert!(stopped, "the robot never stopped while blind");
}
