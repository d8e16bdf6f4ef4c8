//! The trim step that made the committed traces in `tests/data/` (each must stay under 1 MB):
//! it copies a recording's messages on the chosen topics within the first `seconds`, byte for
//! byte with their schemas, channels, log and publish times and sequence numbers, plus its
//! metadata and the attachments whose names start with the given prefixes. Nothing is rewritten;
//! only whole messages, topics and attachments are left out.
//!
//! Make a trace (documented in tests/data/README.md):
//! ```sh
//! TRIM_IN=run.mcap TRIM_OUT=tests/data/x.mcap TRIM_TOPICS=robot/scan,robot/pose_fix \
//!   TRIM_SECONDS=20 TRIM_ATTACHMENTS=configs/,scenario \
//!   cargo test -p perception --test replay_trim -- --ignored --nocapture
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used)] // a test helper

use std::collections::HashMap;
use std::path::Path;

use mcap::records::{MessageHeader, Record};
use mcap::{Compression, WriteOptions};

/// Copies `topics` (all when empty) within `seconds` of the first kept message (all when None)
/// and the attachments named with one of `attachments`' prefixes. Returns the messages kept.
fn trim(input: &Path, output: &Path, topics: &[&str], seconds: Option<f64>, attachments: &[&str]) -> u64 {
    let bytes = std::fs::read(input).unwrap();
    let wanted = |topic: &str| topics.is_empty() || topics.contains(&topic);
    let start = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| wanted(&m.channel.topic))
        .map(|m| m.log_time)
        .min()
        .expect("no message on the chosen topics");
    let end = seconds.map_or(u64::MAX, |s| start + (s * 1e9) as u64);
    let file = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    // Chunks and compression as the recorder writes them (bringup/src/record/sink.rs).
    let mut writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .library("perception/tests/replay_trim")
        .chunk_size(Some(1 << 20))
        .create(file)
        .unwrap();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        match record.unwrap() {
            Record::Metadata(m) => writer.write_metadata(&m).unwrap(),
            Record::Attachment { header, data, .. } if attachments.iter().any(|p| header.name.starts_with(p)) => {
                let a = mcap::Attachment { log_time: header.log_time, create_time: header.create_time, name: header.name, media_type: header.media_type, data };
                writer.attach(&a).unwrap();
            }
            _ => {}
        }
    }
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut kept = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        if !wanted(&m.channel.topic) || m.log_time < start || m.log_time > end {
            continue;
        }
        let id = match channels.get(&m.channel.id) {
            Some(&id) => id,
            None => {
                let schema_id = match &m.channel.schema {
                    Some(s) => writer.add_schema(&s.name, &s.encoding, &s.data).unwrap(),
                    None => 0,
                };
                let id = writer.add_channel(schema_id, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap();
                channels.insert(m.channel.id, id);
                id
            }
        };
        let header = MessageHeader { channel_id: id, sequence: m.sequence, log_time: m.log_time, publish_time: m.publish_time };
        writer.write_to_known_channel(&header, &m.data).unwrap();
        kept += 1;
    }
    writer.finish().unwrap();
    kept
}

#[test]
#[ignore = "a tool: makes a committed trace from the TRIM_* environment variables"]
fn make_trace() {
    let var = |name: &str| std::env::var(name).unwrap_or_default();
    let topics = var("TRIM_TOPICS");
    let topics: Vec<&str> = topics.split(',').filter(|t| !t.is_empty()).collect();
    let attachments = var("TRIM_ATTACHMENTS");
    let attachments: Vec<&str> = attachments.split(',').filter(|t| !t.is_empty()).collect();
    let seconds = std::env::var("TRIM_SECONDS").ok().map(|s| s.parse::<f64>().unwrap());
    let (input, output) = (var("TRIM_IN"), var("TRIM_OUT"));
    let kept = trim(Path::new(&input), Path::new(&output), &topics, seconds, &attachments);
    println!("{output}: {kept} messages, {} bytes", std::fs::metadata(&output).unwrap().len());
}

#[test]
fn trimming_keeps_the_chosen_messages_byte_for_byte() {
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/rt-loop-null-5s.mcap");
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("trimmed.mcap");
    let kept = trim(&input, &output, &["robot/status"], Some(2.0), &["configs/"]);
    let original = std::fs::read(&input).unwrap();
    let start = mcap::MessageStream::new(&original).unwrap().map(|m| m.unwrap()).filter(|m| m.channel.topic == "robot/status").map(|m| m.log_time).min().unwrap();
    let expected: Vec<(u64, u64, u32, Vec<u8>)> = mcap::MessageStream::new(&original)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "robot/status" && m.log_time <= start + 2_000_000_000)
        .map(|m| (m.log_time, m.publish_time, m.sequence, m.data.into_owned()))
        .collect();
    let trimmed = std::fs::read(&output).unwrap();
    let got: Vec<(u64, u64, u32, Vec<u8>)> = mcap::MessageStream::new(&trimmed)
        .unwrap()
        .map(|m| m.unwrap())
        .inspect(|m| assert_eq!(m.channel.topic, "robot/status"))
        .inspect(|m| assert!(m.channel.schema.as_ref().is_some_and(|s| s.name == "robot.Status")))
        .map(|m| (m.log_time, m.publish_time, m.sequence, m.data.into_owned()))
        .collect();
    assert!(!expected.is_empty() && expected.len() < mcap::MessageStream::new(&original).unwrap().count());
    assert_eq!(kept as usize, expected.len());
    assert_eq!(got, expected);
    let summary = mcap::Summary::read(&trimmed).unwrap().unwrap();
    let names: Vec<String> = summary.attachment_indexes.iter().map(|a| a.name.clone()).collect();
    assert!(!names.is_empty() && names.iter().all(|n| n.starts_with("configs/")), "{names:?}");
}
