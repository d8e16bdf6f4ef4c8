//! `robot record` against live publishers in this test process (real shared memory, a real
//! recorder process): every channel arrives with its schema and contents; SIGINT finishes the
//! file; SIGKILL leaves it readable up to the last flush; configs and map are attached.
// Helpers outside #[test] functions unwrap too: a failed setup is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{read_all, report_json, robot, unique_prefix, wait_with_watchdog};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use serde_json::{json, Value};
use shared_types::channel::open;
use shared_types::channels::*;
use shared_types::{Channel, Pose2, Stamp};

fn spawn_recorder(prefix: &str, out: &std::path::Path, extra: &[&str]) -> Child {
    robot()
        .args(["--prefix", prefix, "record", "-o", out.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn node() -> Node<ipc::Service> {
    NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap()
}

/// A publisher on `T`'s channel, returned once the recorder has subscribed to it (30 s watchdog).
fn publisher<T: Channel>(node: &Node<ipc::Service>, prefix: &str) -> Publisher<ipc::Service, T, ()> {
    let service = open::<ipc::Service, T>(node, prefix).unwrap();
    let end = Instant::now() + Duration::from_secs(30);
    while service.dynamic_config().number_of_subscribers() == 0 {
        assert!(Instant::now() < end, "the recorder never subscribed to {}", T::SPEC.name);
        std::thread::sleep(Duration::from_millis(10));
    }
    service.publisher_builder().create().unwrap()
}

fn send<T: Channel + Copy>(publisher: &Publisher<ipc::Service, T, ()>, value: &T) {
    publisher.loan_uninit().unwrap().write_payload(*value).send().unwrap();
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: plain kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

fn timing_batch(first_cycle: u64, t0: u64) -> Box<TimingBatch> {
    let mut batch = Box::new(TimingBatch::EMPTY);
    batch.len = TIMING_BATCH as u32;
    for (i, r) in batch.records.iter_mut().enumerate() {
        let cycle = first_cycle + i as u64;
        let deadline = t0 + cycle * 1_000_000;
        *r = CycleRecord { deadline: Stamp::from_nanos(deadline), wake: Stamp::from_nanos(deadline + 30_000), compute_end: Stamp::from_nanos(deadline + 80_000), cycle, ..Default::default() };
    }
    batch
}

/// Publishes at most each channel's buffer size, so nothing can be overwritten before the
/// recorder drains, whatever the scheduling.
#[test]
fn records_every_channel_with_schemas_and_contents() {
    let prefix = unique_prefix("rec-live");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let child = spawn_recorder(&prefix, &path, &["--no-configs"]);
    let node = node();
    let t0 = Stamp::now().nanos;
    let stamp = |k: u64| Stamp::from_nanos(t0 + k * 1_000_000);

    let odometry = publisher::<Odometry>(&node, &prefix);
    for seq in 0..300 {
        send(&odometry, &Odometry { stamp: stamp(seq), pose_in_map: Pose2::new(seq as f64 * 0.001, 0.5, 0.1), v: 0.2, omega: 0.0, seq, run_state: 2, reserved: [0; 7] });
    }
    let fixes = publisher::<PoseFix>(&node, &prefix);
    for seq in 1..=4 {
        send(&fixes, &PoseFix { scan_stamp: stamp(seq * 100), scan_received_stamp: stamp(seq * 100 + 80), publish_stamp: stamp(seq * 100 + 95), pose_in_map: Pose2::new(1.0, 2.0, 0.5), rms_m: 0.01, inlier_ratio: 0.9, seq, degenerate: false, reset: false, reserved: [0; 6] });
    }
    let paths = publisher::<TimedPath>(&node, &prefix);
    let mut path_msg = Box::new(TimedPath::EMPTY);
    path_msg.plan_id = 7;
    path_msg.stamp = stamp(5);
    path_msg.len = 3;
    path_msg.points[..3].copy_from_slice(&[PathPoint { x: 0.0, y: 0.0, t: 0.0 }, PathPoint { x: 1.0, y: 0.0, t: 5.0 }, PathPoint { x: 1.0, y: 1.0, t: 10.0 }]);
    send(&paths, &*path_msg);
    let safety = publisher::<Safety>(&node, &prefix);
    send(&safety, &Safety { scan_stamp: stamp(1), publish_stamp: stamp(2), nearest_m: 0.4, beams_inside: 0, flags: 5, seq: 1, too_close: false, ..Default::default() });
    let commands = publisher::<Command>(&node, &prefix);
    send(&commands, &Command { stamp: stamp(3), pose_in_map: Pose2::new(3.0, 4.0, 1.0), seq: 1, kind: CommandKind::SetGoal as u32, ..Default::default() });
    let status = publisher::<Status>(&node, &prefix);
    // 100 Hz status: written when something but the counters changes (k = 5, 6: Blocked and
    // back), else 100 ms after the last one written (k = 0; k = 10 is only 40 ms after k = 6).
    for k in 0..=10 {
        let run_state = if k == 5 { 3 } else { 2 };
        send(&status, &Status { stamp: stamp(k * 10), cycles: k * 10, overruns: 1, run_state, ..Default::default() });
    }
    let timing = publisher::<TimingBatch>(&node, &prefix);
    for b in 0..3 {
        send(&timing, &*timing_batch(b * TIMING_BATCH as u64, t0));
    }
    let scans = publisher::<ScanRecord>(&node, &prefix);
    let mut scan = Box::new(ScanRecord::EMPTY);
    scan.scan_stamp = stamp(50);
    scan.angle_min = -2.0;
    scan.angle_increment = 0.01;
    scan.ranges_len = 3;
    scan.ranges_mm[..3].copy_from_slice(&[1500, 7, 2500]);
    scan.points_len = 1;
    scan.points[0] = [0.5, -0.25];
    scan.icp_ns = 12_345;
    send(&scans, &*scan);
    let motor = publisher::<MotorDuties>(&node, &prefix);
    send(&motor, &MotorDuties { stamp: stamp(4), duty_left: 0.25, duty_right: 0.75, seq: 4 });
    let encoder = publisher::<EncoderCounts>(&node, &prefix);
    send(&encoder, &EncoderCounts { stamp: stamp(4), left_pulses: -12, right_pulses: 34 });
    let truth = publisher::<Truth>(&node, &prefix);
    send(&truth, &Truth { stamp: stamp(6), pose_in_map: Pose2::new(1.5, 1.5, 0.0), collisions: 1, ..Default::default() });

    signal(&child, libc::SIGINT);
    let out = wait_with_watchdog(child, Duration::from_secs(30));
    assert!(out.status.success(), "recorder failed: {}", String::from_utf8_lossy(&out.stderr));

    let (messages, clean) = read_all(&path);
    assert!(clean, "a stopped recording ends with its summary");
    // Rows per topic (read_all expands column batches into their rows).
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    let columns = ["robot/odometry", "robot/timing", "sim/motor", "sim/encoder", "sim/truth", "robot/scan_points"];
    for m in &messages {
        *counts.entry(m.topic.as_str()).or_default() += 1;
        let (schema, encoding) = m.schema.clone().unwrap_or_else(|| panic!("{} has no schema", m.topic));
        let expect = if columns.contains(&m.topic.as_str()) {
            ("robot-columns", "robot-columns")
        } else if m.topic.ends_with("_plot") {
            ("protobuf", "protobuf")
        } else {
            ("jsonschema", "json")
        };
        assert_eq!((encoding.as_str(), m.encoding.as_str()), expect, "{} ({schema})", m.topic);
    }
    let expected = [
        ("robot/odometry", 300), ("robot/pose_fix", 4), ("robot/path", 1), ("robot/safety", 1), ("robot/command", 1),
        ("robot/status", 3), ("robot/timing", 300), ("robot/scan", 1), ("sim/motor", 1), ("sim/encoder", 1), ("sim/truth", 1),
        // The viewer's odometry pose: every 100 ms of odometry stamps (0, 100, 200 ms).
        ("robot/odometry_pose", 3), ("sim/truth_pose", 1), ("robot/scan_points", 1),
        // Plottable protobuf twins: odometry every 50 ms of its stamps (0, 50, …, 250 ms), the
        // others' one sample; the timing figures once per batch.
        ("robot/odometry_plot", 6), ("sim/motor_plot", 1), ("sim/encoder_plot", 1), ("sim/truth_plot", 1), ("robot/timing_summary", 3),
    ];
    for (topic, n) in expected {
        assert_eq!(counts.get(topic).copied(), Some(n), "{topic}: {counts:?}");
    }
    // Messages in the file: 300 odometry rows in 3 batches of 100, the 3 timing batches as 3.
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let on_file = |topic: &str| summary.channels.values().find(|c| c.topic == topic).and_then(|c| summary.stats.as_ref().unwrap().channel_message_counts.get(&c.id).copied());
    assert_eq!((on_file("robot/odometry"), on_file("robot/timing")), (Some(3), Some(3)));
    // tf: the static base → laser and map → base every 50 ms of odometry stamps (0, 50, …, 250 ms).
    assert_eq!(counts.get("tf").copied(), Some(1 + 6), "{counts:?}");
    let states: Vec<(u64, u64)> = on_topic(&messages, "robot/status").map(|m| (m.value["cycles"].as_u64().unwrap(), m.value["run_state"].as_u64().unwrap())).collect();
    assert_eq!(states, [(0, 2), (50, 3), (60, 2)]);

    let on = |topic: &'static str| messages.iter().filter(move |m| m.topic == topic);
    let schema_of = |topic: &'static str| on(topic).next().unwrap().schema.clone().unwrap().0;
    assert_eq!(schema_of("robot/scan"), "foxglove.LaserScan");
    assert_eq!(schema_of("robot/odometry_pose"), "foxglove.PoseInFrame");
    assert_eq!(schema_of("robot/pose_fix"), "foxglove.PoseInFrame");
    assert_eq!(schema_of("sim/truth_pose"), "foxglove.PoseInFrame");
    let truth = on("sim/truth").next().unwrap();
    assert_eq!((&truth.value["x"], &truth.value["collisions"]), (&json!(1.5), &json!(1)), "f32, 1.5 exact");
    assert_eq!(schema_of("robot/path"), "foxglove.SceneUpdate");
    assert_eq!(schema_of("tf"), "foxglove.FrameTransform");

    let seqs: Vec<u64> = on("robot/odometry").map(|m| m.value["seq"].as_u64().unwrap()).collect();
    assert_eq!(seqs, (0..300).collect::<Vec<_>>(), "odometry in order, none lost");
    let row = on("robot/odometry").nth(150).unwrap();
    assert_eq!(row.value["stamp"], json!(t0 + 150 * 1_000_000), "every row keeps its own stamp");
    assert_eq!(row.log_time, t0 + 199 * 1_000_000, "a batch's log time is its newest row's stamp");
    assert_eq!(row.value["x"].as_f64().unwrap(), f64::from(0.15f32), "x as f32");
    assert_eq!((row.value["theta"].as_f64().unwrap(), &row.value["run_state"]), (f64::from(0.1f32), &json!(2)));
    let odo = on("robot/odometry_pose").nth(1).unwrap();
    assert_eq!(odo.log_time, t0 + 100 * 1_000_000, "log time is the message's own stamp");
    assert_eq!((&odo.value["frame_id"], &odo.value["seq"]), (&json!("map"), &json!(100)));
    assert!((odo.value["pose"]["position"]["x"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    assert!((odo.value["pose"]["orientation"]["z"].as_f64().unwrap() - (0.05f64).sin()).abs() < 1e-12);

    let fix = on("robot/pose_fix").nth(2).unwrap();
    assert_eq!((&fix.value["seq"], &fix.value["scan_received_stamp"]), (&json!(3), &json!(t0 + 380 * 1_000_000)));
    let path_value = &on("robot/path").next().unwrap().value;
    assert_eq!(path_value["plan_id"], json!(7));
    assert_eq!(path_value["entities"][0]["lines"][0]["points"].as_array().unwrap().len(), 3);
    assert_eq!(path_value["timed_points"][2], json!([1.0, 1.0, 10.0]));
    let scan_value = &on("robot/scan").next().unwrap().value;
    assert_eq!(scan_value["ranges"], json!([1.5, 0.0, 2.5]), "error code 7 drawn as 0 m");
    assert_eq!(scan_value["range_codes"], json!([[1, 7]]), "the code kept beside");
    assert_eq!((&scan_value["start_angle"], &scan_value["frame_id"]), (&json!(-2.0), &json!("laser")));
    assert!((scan_value["end_angle"].as_f64().unwrap() + 1.98).abs() < 1e-12);
    assert_eq!((&scan_value["angle_min"], &scan_value["angle_increment"]), (&json!(-2.0), &json!(0.01)));
    assert_eq!((&scan_value["points"], &scan_value["icp_ns"]), (&json!(1), &json!(12_345)));
    let point = on("robot/scan_points").next().unwrap();
    assert_eq!((&point.value["x_mm"], &point.value["y_mm"], &point.value["obstacle"]), (&json!(500), &json!(-250), &json!(false)));
    assert_eq!(point.log_time, t0 + 50 * 1_000_000, "a scan's points carry its stamp");
    assert_eq!(on("robot/command").next().unwrap().value["kind"], json!(3));
    assert_eq!(on("sim/encoder").next().unwrap().value["right_pulses"], json!(34));
    let cycles: Vec<_> = on("robot/timing").collect();
    assert_eq!((&cycles[299].value["cycle"], &cycles[299].value["wake"]), (&json!(299), &json!(t0 + 299 * 1_000_000 + 30_000)));
    assert_eq!(on("sim/motor").next().unwrap().value["duty_right"], json!(0.75));

    // Every plotted path of the shipped Foxglove layout names a topic this recording has.
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/foxglove-layout.json")).unwrap()).unwrap();
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for path in panel["paths"].as_array().into_iter().flatten() {
            let topic = path["value"].as_str().unwrap().split('.').next().unwrap();
            assert!(counts.contains_key(topic), "layout panel {id} plots {topic}, not in the recording: {counts:?}");
        }
    }
    // The plot twins decode with the descriptor set the file carries (common/protobuf.rs).
    let plots: Vec<_> = on("robot/odometry_plot").collect();
    assert_eq!(schema_of("robot/odometry_plot"), "robot.OdometryPlot");
    assert_eq!(plots[3].log_time, t0 + 150 * 1_000_000, "the kept sample's own stamp");
    assert_eq!(plots[3].value["x"].as_f64().unwrap(), f64::from(0.15f32));
    assert_eq!((plots[3].value["y"].as_f64().unwrap(), &plots[3].value["run_state"]), (0.5, &json!(2)));
    assert_eq!((plots[3].value["v"].as_f64().unwrap(), plots[3].value["omega"].as_f64().unwrap()), (f64::from(0.2f32), 0.0));
    let encoder_plot = &on("sim/encoder_plot").next().unwrap().value;
    assert_eq!((&encoder_plot["left_pulses"], &encoder_plot["right_pulses"]), (&json!(-12), &json!(34)));
    assert_eq!(on("sim/motor_plot").next().unwrap().value["duty_left"], json!(0.25));
    assert_eq!(on("sim/truth_plot").next().unwrap().value["collisions"], json!(1));
    let summary_value = &on("robot/timing_summary").next().unwrap().value;
    assert_eq!((&summary_value["cycles"], summary_value["wake_latency_max_us"].as_f64().unwrap()), (&json!(100), 30.0));

    let report = report_json(&path, &[]);
    assert_eq!((&report["cycles"], &report["cycles_lost"], &report["period_ns"]), (&json!(300), &json!(0), &json!(1_000_000)));
    assert_eq!(report["wake_latency_ns"]["max_ns"], json!(30_000));
    assert_eq!(report["scan_to_fix_ns"]["p50_ns"], json!(15_000_000));

    // The Python reader counts MCAP messages: column topics in batches.
    let python_expected: Vec<(&str, usize)> = expected.iter().map(|&(t, n)| (t, if columns.contains(&t) { n.div_ceil(100) } else { n })).collect();
    python_reader_check(&path, &python_expected);
}

fn on_topic<'a>(messages: &'a [common::Read_], topic: &'static str) -> impl Iterator<Item = &'a common::Read_> {
    messages.iter().filter(move |m| m.topic == topic)
}

/// Under `CI=true` a missing tool fails the test (`.ci/run` installs it); elsewhere it is skipped
/// with a note.
fn skip_unless_ci(note: &str) {
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}: missing on CI (.ci/run installs it)");
    eprintln!("note: {note}; skipping");
}

/// The Python `mcap` package as a second official reader, and Foxglove's protobuf decoder
/// (`pip install mcap mcap-protobuf-support`; `.ci/run` installs both).
fn python_reader_check(path: &std::path::Path, expected: &[(&str, usize)]) {
    let script = r#"
import json, sys
from mcap.reader import make_reader
counts = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        assert schema is not None, channel.topic
        if channel.message_encoding == "robot-columns":
            assert schema.encoding == "robot-columns" and json.loads(schema.data)["columns"], channel.topic
        elif channel.message_encoding == "protobuf":
            assert schema.encoding == "protobuf", channel.topic
        else:
            assert schema.encoding == "jsonschema", channel.topic
            json.loads(schema.data)
    for schema, channel, message in reader.iter_messages():
        if channel.message_encoding == "json":
            json.loads(message.data)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
try:
    from mcap_protobuf.decoder import DecoderFactory
except ImportError:
    DecoderFactory = None
if DecoderFactory is not None:
    # Foxglove's own protobuf decoder for MCAP, from the FileDescriptorSet in the schema.
    with open(sys.argv[1], "rb") as f:
        for schema, channel, message, proto in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["robot/odometry_plot", "sim/encoder_plot"]):
            counts.setdefault("decoded " + channel.topic, []).append({fd.name: v for fd, v in proto.ListFields()})
print(json.dumps(counts))
"#;
    let probe = std::process::Command::new("python3").args(["-c", "import mcap"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        skip_unless_ci("python3 with the `mcap` package not found (pip install mcap): the Python reader check");
        return;
    }
    let out = std::process::Command::new("python3").args(["-c", script, path.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "python mcap reader: {}", String::from_utf8_lossy(&out.stderr));
    let counts: BTreeMap<String, Value> = serde_json::from_slice(&out.stdout).unwrap();
    for (topic, n) in expected {
        assert_eq!(counts.get(*topic).and_then(Value::as_u64), Some(*n as u64), "python reader, {topic}");
    }
    match counts.get("decoded robot/odometry_plot") {
        Some(decoded) => {
            // Field values as Foxglove's decoder sees them (proto3 leaves zeros out).
            assert_eq!(decoded.as_array().map(Vec::len), Some(6));
            assert_eq!(decoded[3]["x"].as_f64(), Some(f64::from(0.15f32)), "{decoded}");
            assert_eq!(decoded[3]["run_state"], json!(2));
            let encoder = &counts["decoded sim/encoder_plot"][0];
            assert_eq!((&encoder["left_pulses"], &encoder["right_pulses"]), (&json!(-12), &json!(34)));
        }
        None => skip_unless_ci("python `mcap-protobuf-support` not found (pip install mcap-protobuf-support): Foxglove's protobuf decoder check"),
    }
}

#[test]
fn sigkill_leaves_a_file_readable_up_to_its_last_flush() {
    let prefix = unique_prefix("rec-kill");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let child = spawn_recorder(&prefix, &path, &["--no-configs"]);
    let stop = Arc::new(AtomicBool::new(false));
    let (thread_stop, thread_prefix) = (stop.clone(), prefix.clone());
    let publishing = std::thread::spawn(move || {
        let node = node();
        let timing = publisher::<TimingBatch>(&node, &thread_prefix);
        let t0 = Stamp::now().nanos;
        let mut first = 0;
        while !thread_stop.load(Ordering::SeqCst) && first < 1_000_000 {
            send(&timing, &*timing_batch(first, t0));
            first += TIMING_BATCH as u64;
            std::thread::sleep(Duration::from_millis(10));
        }
    });
    // Wait (30 s watchdog) until flushed chunks hold at least 20 batches, then kill hard.
    let end = Instant::now() + Duration::from_secs(30);
    let readable = loop {
        let n = if path.exists() { read_all(&path).0.iter().filter(|m| m.topic == "robot/timing").count() } else { 0 };
        // Rows: read_all expands the column batches.
        if n >= 20 * TIMING_BATCH {
            break n;
        }
        assert!(Instant::now() < end, "no flushed data after 30 s ({n} cycle records)");
        std::thread::sleep(Duration::from_millis(100));
    };
    signal(&child, libc::SIGKILL);
    let out = wait_with_watchdog(child, Duration::from_secs(10));
    assert!(!out.status.success());
    stop.store(true, Ordering::SeqCst);
    publishing.join().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    assert!(!bytes.ends_with(mcap::MAGIC), "a killed recorder writes no footer");
    let (messages, _) = read_all(&path);
    let cycles = messages.iter().filter(|m| m.topic == "robot/timing").count();
    assert!(cycles >= readable, "{cycles} cycle records now, {readable} were readable before the kill");
    let report = report_json(&path, &[]);
    assert!(report["warning"].as_str().unwrap().contains("ends without its summary"));
    assert_eq!(report["cycles"], json!(cycles));
    assert_eq!(report["cycles_lost"], json!(0));
}

#[test]
fn configs_and_map_are_attached_and_the_map_is_a_grid() {
    let prefix = unique_prefix("rec-cfg");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("configs.mcap");
    let configs = shared_types::config::repo_configs_dir();
    let child = spawn_recorder(&prefix, &path, &["--config-dir", configs.to_str().unwrap(), "--duration", "0.5"]);
    let out = wait_with_watchdog(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let names: Vec<String> = summary.attachment_indexes.iter().map(|a| a.name.clone()).collect();
    for name in ["configs/robot.toml", "configs/rt-loop.toml", "configs/perception.toml", "map/lab.yaml", "map/lab.pgm"] {
        assert!(names.iter().any(|n| n == name), "{name} not attached: {names:?}");
    }
    let robot_toml = summary.attachment_indexes.iter().find(|a| a.name == "configs/robot.toml").unwrap();
    let attachment = mcap::read::attachment(&bytes, robot_toml).unwrap();
    assert_eq!(attachment.data.as_ref(), std::fs::read(configs.join("robot.toml")).unwrap().as_slice());
    assert_eq!(summary.metadata_indexes.iter().filter(|m| m.name == "recording").count(), 1);
    for channel in summary.channels.values() {
        assert!(channel.schema.is_some(), "{} has no schema", channel.topic);
    }

    let (messages, _) = read_all(&path);
    let grid = &messages.iter().find(|m| m.topic == "robot/map").expect("a map message").value;
    let (_, map) = shared_types::map::load_map(&configs.join("../maps/lab.yaml")).unwrap();
    assert_eq!((&grid["column_count"], &grid["row_stride"], &grid["cell_stride"]), (&json!(map.width), &json!(map.width), &json!(1)));
    assert_eq!(grid["fields"][0]["type"], json!(2), "INT8");
    let data = grid["data"].as_str().unwrap();
    assert_eq!(data.len(), (map.width * map.height).div_ceil(3) * 4, "one byte per cell, base64");
    let laser = messages.iter().find(|m| m.topic == "tf" && m.value["child_frame_id"] == json!("laser")).expect("base → laser");
    assert_eq!(laser.value["parent_frame_id"], json!("base"));
}

#[test]
fn sigterm_finishes_the_file() {
    let prefix = unique_prefix("rec-term");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("term.mcap");
    let child = spawn_recorder(&prefix, &path, &["--no-configs"]);
    let node = node();
    let status = publisher::<Status>(&node, &prefix);
    // 100 ms apart: each one is written (the recorder thins 100 Hz status to changes and 10 Hz).
    for k in 1..=5 {
        send(&status, &Status { stamp: Stamp::from_nanos(k * 100_000_000), cycles: k, ..Default::default() });
    }
    signal(&child, libc::SIGTERM);
    let out = wait_with_watchdog(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (messages, clean) = read_all(&path);
    assert!(clean);
    let cycles: Vec<u64> = messages.iter().filter(|m| m.topic == "robot/status").map(|m| m.value["cycles"].as_u64().unwrap()).collect();
    assert_eq!(cycles, vec![1, 2, 3, 4, 5]);
}

#[test]
fn unwritable_output_and_bad_configs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing_dir = dir.path().join("no/such/dir/run.mcap");
    let out = common::run_robot(&["--prefix", &unique_prefix("rec-bad"), "record", "-o", missing_dir.to_str().unwrap(), "--no-configs", "--duration", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no/such/dir/run.mcap") && !stderr.contains("panicked"), "{stderr}");

    let configs = dir.path().join("configs");
    std::fs::create_dir(&configs).unwrap();
    std::fs::write(configs.join("robot.toml"), "this is = not [valid toml\n").unwrap();
    let out_file = dir.path().join("run.mcap");
    let out = common::run_robot(&["--prefix", &unique_prefix("rec-bad"), "record", "-o", out_file.to_str().unwrap(), "--config-dir", configs.to_str().unwrap(), "--duration", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("robot.toml") && !stderr.contains("panicked"), "{stderr}");
}
