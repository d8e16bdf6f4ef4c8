//! The library API as `robot run --record` uses it: start, publish, stop; drop finishes too.

use std::path::PathBuf;

use iceoryx2::prelude::*;
use shared_types::channel::open;
use shared_types::channels::Status;
use shared_types::Stamp;

use super::{start, RecordOptions};

fn prefix(tag: &str) -> String {
    format!("rec-api-{tag}-{}-{}", std::process::id(), Stamp::now().nanos)
}

#[test]
fn start_publish_stop_counts_and_attaches() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("api.mcap");
    let note = dir.path().join("scenario.toml");
    std::fs::write(&note, "description = \"api test\"\n").unwrap();
    let prefix = prefix("stop");
    let options = RecordOptions { attachments: vec![("scenario.toml".into(), note.clone())], ..Default::default() };
    let handle = start(&prefix, &path, options).unwrap();
    // start() returns once subscribed: these three are recorded without waiting.
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let publisher = open::<ipc::Service, Status>(&node, &prefix).unwrap().publisher_builder().create().unwrap();
    for k in 1..=3 {
        publisher.loan_uninit().unwrap().write_payload(Status { stamp: Stamp::from_nanos(k), cycles: k, ..Default::default() }).send().unwrap();
    }
    assert!(handle.is_running());
    let stats = handle.stop().unwrap();
    assert_eq!(stats.per_topic.get("robot/status"), Some(&3));
    assert_eq!(stats.path, path);

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let index = summary.attachment_indexes.iter().find(|a| a.name == "scenario.toml").unwrap();
    assert_eq!(mcap::read::attachment(&bytes, index).unwrap().data.as_ref(), std::fs::read(&note).unwrap().as_slice());
}

#[test]
fn dropping_the_handle_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    drop(start(&prefix("drop"), &path, RecordOptions::default()).unwrap());
    assert!(std::fs::read(&path).unwrap().ends_with(mcap::MAGIC));
}

#[test]
fn a_missing_attachment_fails_at_start_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = PathBuf::from("/nonexistent/robot.toml");
    let options = RecordOptions { attachments: vec![("configs/robot.toml".into(), missing)], ..Default::default() };
    let error = start(&prefix("missing"), &dir.path().join("x.mcap"), options).err().unwrap();
    assert!(error.to_string().contains("/nonexistent/robot.toml"), "{error}");
}
