//! `robot trace report` on traces whose figures are computed by hand here, on a trace with
//! injected anomalies, and on files that are not (whole) recordings.
// Helpers outside #[test] functions unwrap too: a failed setup is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{batch, report_json, run_robot, write_mcap, Cycle};
use serde_json::{json, Value};

const T0: u64 = 1_000_000_000_000; // 1000 s on CLOCK_MONOTONIC
const MS: u64 = 1_000_000;
const US: u64 = 1_000;

fn get(v: &Value, path: &str) -> Value {
    path.split('.').fold(v.clone(), |v, k| match k.parse::<usize>() {
        Ok(i) => v[i].clone(),
        Err(_) => v[k].clone(),
    })
}

fn assert_close(v: &Value, path: &str, expected: f64) {
    let got = get(v, path).as_f64().unwrap_or_else(|| panic!("{path} missing in {v:#}"));
    assert!((got - expected).abs() < 1e-9, "{path}: {got} ≠ {expected}");
}

fn assert_summary(v: &Value, name: &str, count: u64, p50: u64, p99: u64, p999: u64, max: u64) {
    let s = &v[name];
    assert_eq!(s["count"], json!(count), "{name}.count");
    assert_eq!([&s["p50_ns"], &s["p99_ns"], &s["p999_ns"], &s["max_ns"]], [&json!(p50), &json!(p99), &json!(p999), &json!(max)], "{name}");
}

/// Ten cycles at 1 kHz with latencies, compute times and two pose fixes chosen so every figure
/// can be worked out by hand (comments show the working).
#[test]
fn figures_equal_hand_computed_values() {
    let wake_us = [50, 10, 40, 20, 30, 100, 60, 90, 70, 80];
    let compute_us = [100, 200, 150, 120, 110, 130, 140, 160, 170, 1500];
    // Fix 1 (scan T0−400 ms, received T0−300 ms, published T0−250 ms) applied in cycle 0;
    // fix 2 (scan T0−200 ms, received T0−100 ms, published T0+3.5 ms) applied in cycle 4.
    let fix1 = (T0 - 400 * MS, T0 - 300 * MS, T0 - 250 * MS);
    let fix2 = (T0 - 200 * MS, T0 - 100 * MS, T0 + 3500 * US);
    let cycles: Vec<Cycle> = (0..10)
        .map(|i| {
            let deadline = T0 + i as u64 * MS;
            let wake = deadline + wake_us[i] * US;
            let fix = if i < 4 { fix1 } else { fix2 };
            Cycle {
                deadline,
                wake,
                compute_end: wake + compute_us[i] * US,
                pose_fix_scan_stamp: fix.0,
                pose_fix_publish_stamp: fix.2,
                cycle: 100 + i as u64,
                applied_pose_fix_seq: match i { 0 => 1, 4 => 2, _ => 0 },
            }
        })
        .collect();
    let fix = |seq: u64, f: (u64, u64, u64)| ("robot/pose_fix", "foxglove.PoseInFrame", f.2,
        json!({ "seq": seq, "scan_stamp": f.0, "scan_received_stamp": f.1, "publish_stamp": f.2, "rms_m": 0.01 }));
    let scan = |stamp: u64, d: u64, f: u64, i: u64, p: u64| ("robot/scan", "foxglove.LaserScan", stamp,
        json!({ "scan_stamp": stamp, "publish_stamp": stamp + 60 * MS, "decode_ns": d, "filter_ns": f, "icp_ns": i, "plan_ns": p }));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hand.mcap");
    // The second batch first: the report orders cycles itself.
    write_mcap(&path, &[
        batch(&cycles[6..]),
        fix(1, fix1),
        scan(T0 - 400 * MS, MS, 2 * MS, 30 * MS, 500 * US),
        batch(&cycles[..6]),
        fix(2, fix2),
        scan(T0 - 200 * MS, 3 * MS, MS, 50 * MS, 0),
    ]);
    let r = report_json(&path, &[]);
    assert_eq!(r["cycles"], json!(10));
    assert_eq!(r["cycles_lost"], json!(0));
    assert_eq!(r["period_ns"], json!(MS));
    assert_eq!(r["start_ns"], json!(T0));
    // Last compute end: 9 ms + 80 µs + 1500 µs after T0.
    assert_close(&r, "duration_s", 0.010_58);
    // Wake sorted 10…100 µs: rank ⌈0.5·10⌉ = 5 → 50 µs; ranks ⌈9.9⌉ = ⌈9.99⌉ = 10 → 100 µs.
    assert_summary(&r, "wake_latency_ns", 10, 50 * US, 100 * US, 100 * US, 100 * US);
    assert_eq!(r["wake_latency_ns"]["mean_ns"], json!(55 * US));
    // Compute sorted 100 110 120 130 140 150 160 170 200 1500: rank 5 → 140; mean 2780/10.
    assert_summary(&r, "compute_ns", 10, 140 * US, 1500 * US, 1500 * US, 1500 * US);
    assert_eq!(r["compute_ns"]["mean_ns"], json!(278 * US));
    // Cycle 9 ends 1580 µs after its deadline: 580 µs past the next one, one deadline lost.
    assert_eq!(r["deadline_misses"], json!(1));
    assert_eq!(r["deadlines_skipped"], json!(1));
    let miss = &r["anomalies"]["missed_deadlines"][0];
    assert_eq!((&miss["cycle"], &miss["late_by_ns"], &miss["deadlines_skipped"]), (&json!(109), &json!(580 * US), &json!(1)));
    assert_close(miss, "t_s", 0.009);
    // Scan → fix: 50 ms and 103.5 ms.
    assert_summary(&r, "scan_to_fix_ns", 2, 50 * MS, 103_500 * US, 103_500 * US, 103_500 * US);
    // Fix → applied: cycle 0 woke T0+50 µs, fix 1 published T0−250 ms → 250.05 ms;
    // cycle 4 woke T0+4.03 ms, fix 2 published T0+3.5 ms → 530 µs.
    assert_eq!(r["fixes_applied"], json!(2));
    assert_summary(&r, "fix_to_applied_ns", 2, 530 * US, 250_050 * US, 250_050 * US, 250_050 * US);
    // Age at use: 400.05 ms (cycle 0) and 204.03 ms (cycle 4).
    assert_summary(&r, "fix_age_at_use_ns", 2, 204_030 * US, 400_050 * US, 400_050 * US, 400_050 * US);
    // Age on every cycle: 400.05 401.01 402.04 403.02 (fix 1), 204.03 205.1 206.06 207.09
    // 208.07 209.08 ms (fix 2); the 5th of the sorted ten is 208.07 ms.
    assert_summary(&r, "fix_age_ns", 10, 208_070 * US, 403_020 * US, 403_020 * US, 403_020 * US);
    assert_eq!(r["perception"]["scans"], json!(2));
    assert_summary(&r["perception"], "decode_ns", 2, MS, 3 * MS, 3 * MS, 3 * MS);
    assert_summary(&r["perception"], "icp_ns", 2, 30 * MS, 50 * MS, 50 * MS, 50 * MS);
    assert_summary(&r["perception"], "scan_to_publish_ns", 2, 60 * MS, 60 * MS, 60 * MS, 60 * MS);
    assert_eq!(r["anomalies"]["stale_fix_count"], json!(0));
    assert_eq!(r["anomalies"]["late_wake_burst_count"], json!(0));
}

/// 3000 cycles at 1 kHz (20 µs late, 100 µs compute) with injected: a long compute in cycle
/// 700 and a very late wake in cycle 2500 (missed deadlines; the grid skips as rt-loop's does),
/// 8 late wake-ups from cycle 1200 (a burst) and 4 from 1500 (too short to be one), and a pose
/// fix that ages past 1.5 s from cycle 500 until a new one is applied in cycle 1000.
fn anomalous_trace() -> Vec<Cycle> {
    let (fix_a, fix_b, fix_c) = (T0 - 1000 * MS, T0 + 800 * MS, T0 + 1800 * MS);
    let mut skipped = 0;
    (0..3000u64)
        .map(|i| {
            let deadline = T0 + (i + skipped) * MS;
            let (mut latency, mut compute) = (20 * US, 100 * US);
            if i == 700 {
                compute = 2500 * US; // ends 2520 µs after its deadline: 1520 past the next → 2 lost
            }
            if i == 2500 {
                latency = 1200 * US; // woke after the next deadline; ends 300 µs past it → 1 lost
            }
            if (1200..1208).contains(&i) {
                latency = 350 * US;
            }
            if (1500..1504).contains(&i) {
                latency = 300 * US;
            }
            skipped += match i { 700 => 2, 2500 => 1, _ => 0 };
            let (scan, applied) = match i {
                0..1000 => (fix_a, u64::from(i == 0)),
                1000..2000 => (fix_b, if i == 1000 { 2 } else { 0 }),
                _ => (fix_c, if i == 2000 { 3 } else { 0 }),
            };
            Cycle { deadline, wake: deadline + latency, compute_end: deadline + latency + compute, pose_fix_scan_stamp: scan, pose_fix_publish_stamp: scan + 100 * MS, cycle: i, applied_pose_fix_seq: applied }
        })
        .collect()
}

#[test]
fn injected_anomalies_are_flagged_with_counts_and_times() {
    let cycles = anomalous_trace();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("anomalies.mcap");
    let messages: Vec<_> = cycles.chunks(100).map(batch).collect();
    write_mcap(&path, &messages);
    let svg = dir.path().join("plot.svg");
    let r = report_json(&path, &["--svg", svg.to_str().unwrap()]);
    let a = &r["anomalies"];
    assert_eq!(r["period_ns"], json!(MS), "skipped deadlines must not change the period");

    assert_eq!(a["missed_deadline_count"], json!(2));
    assert_eq!(r["deadlines_skipped"], json!(3));
    let misses = &a["missed_deadlines"];
    assert_eq!((&misses[0]["cycle"], &misses[0]["late_by_ns"], &misses[0]["deadlines_skipped"]), (&json!(700), &json!(1520 * US), &json!(2)));
    assert_close(misses, "0.t_s", 0.700);
    assert_eq!((&misses[1]["cycle"], &misses[1]["late_by_ns"], &misses[1]["deadlines_skipped"]), (&json!(2500), &json!(300 * US), &json!(1)));
    assert_close(misses, "1.t_s", 2.502); // two deadlines skipped at 700, so cycle 2500 is due at 2502 ms
    assert_eq!((&misses[0]["woke_after_next_deadline"], &misses[1]["woke_after_next_deadline"]), (&json!(false), &json!(true)));

    // Age 1 s + i ms + 20 µs > 1.5 s from cycle 500 to 999; after the 2 deadlines skipped at 700
    // cycle 999 is due at 1001 ms, so the oldest is 1 s + 1001 ms + 20 µs.
    assert_eq!(a["stale_fix_count"], json!(1));
    let stale = &a["stale_fixes"][0];
    assert_eq!((&stale["first_cycle"], &stale["last_cycle"], &stale["cycles"], &stale["max_ns"]), (&json!(500), &json!(999), &json!(500), &json!(2_001_020 * US)));
    assert_close(stale, "start_t_s", 0.500_02);
    assert_close(stale, "end_t_s", 1.001_02);

    // One burst (1200…1207, due 2 ms late after the skip at 700); the 4-cycle run is not one.
    assert_eq!(a["late_wake_burst_count"], json!(1));
    let burst = &a["late_wake_bursts"][0];
    assert_eq!((&burst["first_cycle"], &burst["last_cycle"], &burst["cycles"], &burst["max_ns"]), (&json!(1200), &json!(1207), &json!(8), &json!(350 * US)));
    assert_close(burst, "start_t_s", 1.202_35);
    assert_close(burst, "end_t_s", 1.209_35);

    // A lower burst length makes the 4-cycle run one too; a tighter stale limit flags more.
    let r = report_json(&path, &["--burst-cycles", "4", "--stale-fix-s", "1.0"]);
    assert_eq!(r["anomalies"]["late_wake_burst_count"], json!(2));
    assert_eq!(r["anomalies"]["late_wake_bursts"][1]["first_cycle"], json!(1500));
    assert_eq!(r["anomalies"]["stale_fixes"][0]["first_cycle"], json!(0));
    assert!(r["anomalies"]["stale_fix_count"].as_u64().unwrap() >= 2);

    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("stroke=\"red\"").count(), 2, "one red marker per missed deadline");
    assert!(svg.contains("<polyline"));
}

#[test]
fn the_text_report_names_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("anomalies.mcap");
    let messages: Vec<_> = anomalous_trace().chunks(100).map(batch).collect();
    write_mcap(&path, &messages);
    let out = run_robot(&["trace", "report", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("3000 cycles"), "{text}");
    assert!(text.contains("deadline misses: 2 (3 deadlines skipped)"), "{text}");
    assert!(text.contains("cycle 700 at t = 0.7000 s"), "{text}");
    assert!(text.contains("late-wake bursts (≥ 5 cycles > 200 µs): 1"), "{text}");
}

/// `robot trace report … | head`: a reader that closes the pipe early ends the report quietly
/// (Rust's `println!` panics on a closed pipe).
#[test]
fn a_reader_closing_the_pipe_early_is_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("anomalies.mcap");
    let messages: Vec<_> = anomalous_trace().chunks(100).map(batch).collect();
    write_mcap(&path, &messages);
    // A pipe whose read end is closed before the report is written: every write fails EPIPE
    // (Rust ignores SIGPIPE, so the process sees the error, as under `| head`).
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = common::robot().args(["trace", "report", path.to_str().unwrap()]).stdout(writer).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let out = common::wait_with_watchdog(child, std::time::Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.success(), "{stderr}");
}

fn assert_clean_error(out: &std::process::Output, names: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "a clear error, not a panic: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for name in names {
        assert!(stderr.contains(name), "`{name}` missing from: {stderr}");
    }
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "this is not a recording\n").unwrap();
    assert_clean_error(&run_robot(&["trace", "report", not_mcap.to_str().unwrap()]), &["notes.mcap", "not an MCAP file"]);

    let missing = dir.path().join("missing.mcap");
    assert_clean_error(&run_robot(&["trace", "report", missing.to_str().unwrap()]), &["missing.mcap", "cannot read"]);

    // A whole file damaged inside: the chunk bytes are overwritten, the end magic kept.
    let good = dir.path().join("good.mcap");
    write_mcap(&good, &anomalous_trace().chunks(100).map(batch).collect::<Vec<_>>());
    let mut bytes = std::fs::read(&good).unwrap();
    let middle = bytes.len() / 3;
    bytes[middle..middle + 64].fill(0xff);
    let corrupt = dir.path().join("corrupt.mcap");
    std::fs::write(&corrupt, &bytes).unwrap();
    assert_clean_error(&run_robot(&["trace", "report", corrupt.to_str().unwrap()]), &["corrupt.mcap", "corrupt MCAP"]);

    // A message that is not what its topic says.
    let wrong = dir.path().join("wrong.mcap");
    write_mcap(&wrong, &[("robot/timing", "robot.TimingBatch", 5, json!({ "records": [{ "deadline": "soon" }] }))]);
    assert_clean_error(&run_robot(&["trace", "report", wrong.to_str().unwrap()]), &["wrong.mcap", "robot/timing", "message 0"]);

    // Cut short (as by a crash): read up to the cut, with a warning.
    let cut = dir.path().join("cut.mcap");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = run_robot(&["trace", "report", cut.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("cut.mcap") && stderr.contains("ends without its summary"), "{stderr}");
}

/// The figures on a trace recorded from the real rt-loop on this machine (`robot record` beside
/// `rt-loop --motor null --duration 5`, see tests/data/README.md) equal the values computed here
/// straight from its cycle records.
#[test]
fn committed_rt_loop_trace_figures_equal_values_from_its_records() {
    let path = common::data_dir().join("rt-loop-null-5s.mcap");
    let (messages, clean) = common::read_all(&path);
    assert!(clean);
    let mut cycles = Vec::new();
    for m in messages.iter().filter(|m| m.topic == "robot/timing") {
        cycles.extend(m.value["records"].as_array().unwrap().iter().cloned());
    }
    assert!(cycles.len() > 4000, "{} cycles", cycles.len());
    let field = |c: &Value, k: &str| c[k].as_u64().unwrap() as i64;
    let wake: Vec<i64> = cycles.iter().map(|c| field(c, "wake") - field(c, "deadline")).collect();
    let compute: Vec<i64> = cycles.iter().map(|c| field(c, "compute_end") - field(c, "wake")).collect();
    // Records arrive in order with consecutive counters, one deadline step apart unless skipped.
    let pairs: Vec<_> = cycles.windows(2).collect();
    assert!(pairs.iter().all(|w| field(&w[1], "cycle") == field(&w[0], "cycle") + 1));
    let period = 1_000_000;
    let misses: Vec<i64> = cycles.iter().filter(|c| field(c, "compute_end") >= field(c, "deadline") + period).map(|c| field(c, "cycle")).collect();

    let r = report_json(&path, &[]);
    assert_eq!(r["cycles"], json!(cycles.len()));
    assert_eq!(r["period_ns"], json!(period));
    for (name, values) in [("wake_latency_ns", &wake), ("compute_ns", &compute)] {
        let s = &r[name];
        assert_eq!(s["p50_ns"], json!(common::nearest_rank(values, 500)), "{name} p50");
        assert_eq!(s["p99_ns"], json!(common::nearest_rank(values, 990)), "{name} p99");
        assert_eq!(s["p999_ns"], json!(common::nearest_rank(values, 999)), "{name} p99.9");
        assert_eq!(s["max_ns"], json!(values.iter().max().unwrap()), "{name} max");
    }
    assert_eq!(r["deadline_misses"], json!(misses.len()));
    let flagged: Vec<i64> = r["anomalies"]["missed_deadlines"].as_array().unwrap().iter().map(|m| m["cycle"].as_i64().unwrap()).collect();
    assert_eq!(flagged, misses);
    // The recording has every channel with a schema, the map and the transforms.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut topics: Vec<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
    topics.sort_unstable();
    let mut expected: Vec<&str> = shared_types::channels::ALL.iter().map(|s| s.name).chain(["robot/map", "tf"]).collect();
    expected.sort_unstable();
    assert_eq!(topics, expected);
    assert!(summary.channels.values().all(|c| c.schema.as_ref().is_some_and(|s| s.encoding == "jsonschema")));
}
