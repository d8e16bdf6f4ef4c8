//! Real MCAP files written with the official writer (as the recorder does), read back.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::*;

#[derive(Debug, Deserialize, PartialEq)]
struct Fix {
    seq: u64,
    x: f64,
}

/// Writes `messages` (topic, JSON) in order, an attachment, and (when `finish`) the summary.
/// Each message is flushed into its own chunk, so a cut file keeps the earlier ones.
fn write(path: &Path, messages: &[(&str, &str)], finish: bool) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().compression(None).profile("").create(file).unwrap();
    let mut channels = BTreeMap::new();
    for (i, (topic, data)) in messages.iter().enumerate() {
        let id = match channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema = w.add_schema(topic, "jsonschema", b"{}").unwrap();
                let id = w.add_channel(schema, topic, "json", &BTreeMap::new()).unwrap();
                channels.insert(*topic, id);
                id
            }
        };
        let header = mcap::records::MessageHeader { channel_id: id, sequence: i as u32, log_time: 1000 + i as u64, publish_time: 0 };
        w.write_to_known_channel(&header, data.as_bytes()).unwrap();
        w.flush().unwrap();
    }
    let attachment = mcap::Attachment { log_time: 0, create_time: 0, name: "configs/robot.toml".into(), media_type: "application/toml".into(), data: b"a = 1\n".to_vec().into() };
    w.attach(&attachment).unwrap();
    if finish {
        w.finish().unwrap();
    } else {
        w.flush().unwrap();
        // Dropping an unfinished writer would write the summary: leak it, as a killed recorder.
        std::mem::forget(w);
    }
}

fn temp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    (dir, path)
}

fn fixes(file: &McapFile) -> (Vec<Fix>, ReadSummary) {
    let mut out = Vec::new();
    let read = file
        .for_each_message(|m| {
            if m.topic == "robot/pose_fix" {
                out.push(m.decode()?);
            }
            Ok(())
        })
        .unwrap();
    (out, read)
}

#[test]
fn messages_come_in_file_order_with_their_topics_and_floats_exact() {
    let (_dir, path) = temp("run.mcap");
    // 0.1 + 0.2 printed by serde_json: parses back to the same bits only with float_roundtrip.
    let x: f64 = 0.1 + 0.2;
    let fix = format!("{{\"seq\":2,\"x\":{}}}", serde_json::to_string(&x).unwrap());
    write(&path, &[("robot/pose_fix", "{\"seq\":1,\"x\":1.5}"), ("robot/scan", "{}"), ("robot/pose_fix", &fix)], true);
    let file = McapFile::open(&path).unwrap();
    assert!(file.is_complete());
    let mut topics = Vec::new();
    file.for_each_message(|m| {
        topics.push((m.topic.to_string(), m.index, m.log_time));
        Ok(())
    })
    .unwrap();
    assert_eq!(topics, [("robot/pose_fix".to_string(), 0, 1000), ("robot/scan".into(), 1, 1001), ("robot/pose_fix".into(), 2, 1002)]);
    let (got, read) = fixes(&file);
    assert_eq!(read, ReadSummary { messages: 3, warning: None });
    assert_eq!(got[0], Fix { seq: 1, x: 1.5 });
    assert_eq!(got[1].x.to_bits(), x.to_bits());
    assert_eq!(file.attachments().unwrap(), vec![("configs/robot.toml".to_string(), b"a = 1\n".to_vec())]);
}

#[test]
fn a_message_without_its_fields_names_file_topic_and_index() {
    let (_dir, path) = temp("bad.mcap");
    write(&path, &[("robot/pose_fix", "{\"seq\":1,\"x\":1.0}"), ("robot/pose_fix", "{\"seq\":2}")], true);
    let file = McapFile::open(&path).unwrap();
    let e = file.for_each_message(|m| m.decode::<Fix>().map(drop)).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, RecordingError::Message { index: 1, log_time: 1001, .. }), "{e:?}");
    assert!(text.contains("bad.mcap") && text.contains("robot/pose_fix") && text.contains("missing field `x`"), "{text}");
}

#[test]
fn a_cut_short_recording_is_read_to_its_last_chunk_with_a_warning() {
    let (_dir, path) = temp("cut.mcap");
    write(&path, &[("robot/pose_fix", "{\"seq\":1,\"x\":1.0}"), ("robot/pose_fix", "{\"seq\":2,\"x\":2.0}")], false);
    let bytes = std::fs::read(&path).unwrap();
    // Cut into the last record as a killed recorder would leave it.
    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    let file = McapFile::open(&path).unwrap();
    assert!(!file.is_complete());
    let (got, read) = fixes(&file);
    assert_eq!(got.len(), 2, "both chunks were flushed before the cut");
    let warning = read.warning.unwrap();
    assert!(warning.contains("cut.mcap") && warning.contains("ends without its summary"), "{warning}");
    assert!(file.attachments().unwrap().is_empty(), "no summary, no attachment index");
}

#[test]
fn damage_inside_a_complete_file_is_an_error() {
    let (_dir, path) = temp("damaged.mcap");
    write(&path, &[("robot/pose_fix", "{\"seq\":1,\"x\":1.0}"), ("robot/pose_fix", "{\"seq\":2,\"x\":2.0}")], true);
    let mut bytes = std::fs::read(&path).unwrap();
    // Everything between the two magics overwritten: the first record's length runs past the end.
    let len = bytes.len();
    bytes[8..len - 8].fill(0xFF);
    std::fs::write(&path, &bytes).unwrap();
    let file = McapFile::open(&path).unwrap();
    let e = file.for_each_message(|m| m.decode::<Fix>().map(drop)).unwrap_err();
    assert!(e.to_string().contains("damaged.mcap"), "{e}");
}

#[test]
fn a_file_that_is_not_mcap_or_absent_is_named() {
    let (dir, path) = temp("notes.mcap");
    std::fs::write(&path, b"just some notes\n").unwrap();
    let e = McapFile::open(&path).unwrap_err();
    assert!(matches!(e, RecordingError::NotMcap { .. }) && e.to_string().contains("notes.mcap"), "{e}");
    let e = McapFile::open(&dir.path().join("absent.mcap")).unwrap_err();
    assert!(matches!(e, RecordingError::Io { .. }) && e.to_string().contains("absent.mcap"), "{e}");
}

#[test]
fn column_batches_and_old_json_batches_read_as_rows() {
    #[derive(Debug, Deserialize, PartialEq)]
    struct Cycle {
        cycle: u64,
        wake: u64,
    }
    let (_dir, path) = temp("columns.mcap");
    let layout = columns::Schema::new(vec![columns::Column::new("cycle", columns::Kind::U64, ""), columns::Column::new("wake", columns::Kind::U64, "")]).unwrap();
    let rows: Vec<Vec<columns::Cell>> = (0..3u64).map(|i| vec![columns::Cell::U64(i), columns::Cell::U64(1_000_000 * i + 7)]).collect();
    let data = layout.encode(&rows).unwrap();
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new().compression(None).profile("").create(file).unwrap();
        let schema = w.add_schema("robot.TimingBatchColumns", columns::ENCODING, &layout.to_json()).unwrap();
        let id = w.add_channel(schema, "robot/timing", columns::ENCODING, &BTreeMap::new()).unwrap();
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: id, sequence: 0, log_time: 5, publish_time: 5 }, &data).unwrap();
        let schema = w.add_schema("robot.TimingBatch", "jsonschema", b"{}").unwrap();
        let old = w.add_channel(schema, "old/timing", "json", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: old, sequence: 1, log_time: 6, publish_time: 6 }, br#"{"records":[{"cycle":9,"wake":10}]}"#).unwrap();
        w.finish().unwrap();
    }
    let file = McapFile::open(&path).unwrap();
    let mut got = Vec::new();
    file.for_each_message(|m| {
        if m.topic == "robot/timing" {
            assert!(m.decode::<Cycle>().unwrap_err().to_string().contains("records()"));
        }
        got.extend(m.records::<Cycle>()?);
        Ok(())
    })
    .unwrap();
    assert_eq!(got, [Cycle { cycle: 0, wake: 7 }, Cycle { cycle: 1, wake: 1_000_007 }, Cycle { cycle: 2, wake: 2_000_007 }, Cycle { cycle: 9, wake: 10 }]);
}
