//! Helpers shared by the recorder and trace-report tests: running `robot` with a watchdog,
//! writing MCAP traces by hand, reading recordings with the official `mcap` reader.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

pub mod protobuf;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

/// The `robot` binary under test.
pub fn robot() -> Command {
    Command::new(env!("CARGO_BIN_EXE_robot"))
}

/// A prefix no other test or run uses.
pub fn unique_prefix(tag: &str) -> String {
    format!("test-{tag}-{}-{}", std::process::id(), shared_types::Stamp::now().nanos)
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// sim, perception and rt-loop beside `robot` (what `robot run` starts), built from this tree
/// in `robot`'s profile: always asked for, so a stale sibling is never run (cargo does nothing
/// when they are fresh).
pub fn ensure_siblings() {
    let dir = Path::new(env!("CARGO_BIN_EXE_robot")).parent().unwrap().to_path_buf();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    // `--workspace --bins`, as `robot run` and the system tests build them: the same package set
    // resolves the same features, so CI builds the dependencies once for all three, not twice.
    build.current_dir(repo()).args(["build", "--workspace", "--bins"]);
    if dir.file_name().is_some_and(|n| n == "release") {
        build.arg("--release");
    }
    assert!(build.status().unwrap().success(), "cannot build sim, perception, rt-loop");
}

/// The repository's `tests/data/`.
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data")
}

/// Waits for `child` at most `limit`, killing it (and failing) past that: no test hangs.
pub fn wait_with_watchdog(mut child: Child, limit: Duration) -> Output {
    let end = Instant::now() + limit;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(20)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("child did not finish within {limit:?}");
            }
        }
    }
    let mut stdout = Vec::new();
    let mut stderr = Vec::new();
    if let Some(mut s) = child.stdout.take() {
        s.read_to_end(&mut stdout).unwrap();
    }
    if let Some(mut s) = child.stderr.take() {
        s.read_to_end(&mut stderr).unwrap();
    }
    Output { status: child.wait().unwrap(), stdout, stderr }
}

/// Runs `robot args…` to completion (60 s watchdog).
pub fn run_robot(args: &[&str]) -> Output {
    let child = robot().args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    wait_with_watchdog(child, Duration::from_secs(60))
}

/// `robot trace report FILE --json extra…` as JSON; fails the test on a non-zero exit.
pub fn report_json(file: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["trace", "report", file.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let out = run_robot(&args);
    assert!(out.status.success(), "trace report failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// One cycle record as the recorder writes it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cycle {
    pub deadline: u64,
    pub wake: u64,
    pub compute_end: u64,
    pub pose_fix_scan_stamp: u64,
    pub pose_fix_publish_stamp: u64,
    pub cycle: u64,
    pub applied_pose_fix_seq: u64,
}

impl Cycle {
    pub fn json(&self) -> Value {
        json!({ "deadline": self.deadline, "wake": self.wake, "compute_end": self.compute_end,
                "pose_fix_scan_stamp": self.pose_fix_scan_stamp, "pose_fix_publish_stamp": self.pose_fix_publish_stamp,
                "safety_scan_stamp": 0, "cycle": self.cycle, "applied_pose_fix_seq": self.applied_pose_fix_seq })
    }
}

/// Writes `messages` (topic, schema name, log time, JSON) to a finished MCAP file.
pub fn write_mcap(path: &Path, messages: &[(&str, &str, u64, Value)]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut writer = mcap::Writer::new(file).unwrap();
    let mut channels = BTreeMap::new();
    for (topic, schema, log_time, value) in messages {
        let id = *channels.entry(topic.to_string()).or_insert_with(|| {
            let schema_id = writer.add_schema(schema, "jsonschema", br#"{"type":"object"}"#).unwrap();
            writer.add_channel(schema_id, topic, "json", &BTreeMap::new()).unwrap()
        });
        let header = mcap::records::MessageHeader { channel_id: id, sequence: 0, log_time: *log_time, publish_time: *log_time };
        writer.write_to_known_channel(&header, &serde_json::to_vec(value).unwrap()).unwrap();
    }
    writer.finish().unwrap();
}

/// A `robot/timing` message holding `cycles`.
pub fn batch(cycles: &[Cycle]) -> (&'static str, &'static str, u64, Value) {
    let records: Vec<Value> = cycles.iter().map(Cycle::json).collect();
    ("robot/timing", "robot.TimingBatch", cycles.last().map(|c| c.compute_end).unwrap_or(0), json!({ "records": records }))
}

/// A message read back.
#[derive(Debug, Clone)]
pub struct Read_ {
    pub topic: String,
    pub schema: Option<(String, String)>,
    pub encoding: String,
    pub log_time: u64,
    pub value: Value,
}

/// Every message of `path` with the official reader, in file order; also returns whether the
/// file ended cleanly (an interrupted recording ends in an error after its last whole chunk).
pub fn read_all(path: &Path) -> (Vec<Read_>, bool) {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    let mut clean = true;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        match message {
            Ok(m) => {
                let read = |value| Read_ {
                    topic: m.channel.topic.clone(),
                    schema: m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone())),
                    encoding: m.channel.message_encoding.clone(),
                    log_time: m.log_time,
                    value,
                };
                if m.channel.message_encoding == recording::columns::ENCODING {
                    // A column batch: one entry per row, decoded with the layout in its schema.
                    let layout = recording::columns::Schema::parse(&m.channel.schema.as_ref().unwrap().data).unwrap();
                    out.extend(layout.decode(&m.data).unwrap().into_iter().map(|row| read(Value::Object(row))));
                } else if m.channel.message_encoding == "protobuf" {
                    // A plot topic: decoded with the descriptor set its schema carries.
                    let schema = m.channel.schema.as_ref().unwrap();
                    out.push(read(protobuf::decode(&schema.data, &schema.name, &m.data)));
                } else {
                    out.push(read(serde_json::from_slice(&m.data).unwrap()));
                }
            }
            Err(_) => {
                clean = false;
                break;
            }
        }
    }
    (out, clean)
}

/// Nearest-rank percentile (permille) of `values`, computed independently of the report.
pub fn nearest_rank(values: &[i64], permille: usize) -> i64 {
    let mut v = values.to_vec();
    v.sort();
    let rank = ((v.len() * permille) as f64 / 1000.0).ceil() as usize;
    v[rank.max(1) - 1]
}
