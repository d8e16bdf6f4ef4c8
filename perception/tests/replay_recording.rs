//! `perception replay` on the committed recording of a real run (tests/data/README.md): every
//! recorded pose fix comes out of the pipeline again bit for bit; a changed fix is caught; bad
//! files are errors that name the file and what is wrong.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::path::{Path, PathBuf};
use std::process::Command;

use perception::replay::{load, replay, Recording, ReplayError, ReplayReport};
use recording::RecordingError;
use shared_types::config::{repo_configs_dir, PerceptionConfig, RobotConfig};
use shared_types::map::load_map;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data").join(name)
}

const TRACE: &str = "thesis-fast-perception-9s.mcap";

/// The configs the recording was made with: its attached copies (`robot run --config-dir
/// configs/fast` attaches them), so later edits of configs/fast do not change what is replayed.
fn replay_with_recorded_configs(recording: &Recording) -> ReplayReport {
    let dir = repo_configs_dir().join("fast");
    let config: PerceptionConfig = recording.attached_config("configs/perception.toml", &dir.join("perception.toml")).unwrap().unwrap();
    let robot: RobotConfig = recording.attached_config("configs/robot.toml", &dir.join("robot.toml")).unwrap().unwrap();
    let (_, grid) = load_map(&config.map_yaml(&dir)).unwrap();
    replay(recording, &grid, &config, &robot).unwrap()
}

fn assert_exact(trace: &str) -> ReplayReport {
    let recording = load(&data(trace)).unwrap();
    assert!(recording.warning.is_none(), "{:?}", recording.warning);
    let report = replay_with_recorded_configs(&recording);
    println!("{trace}: {report:?}");
    // Each recording holds a real start: scans before the operator's pose, the first match
    // (searched around that pose), then fixes while driving.
    assert!(report.scans_without_pose >= 1, "{report:?}");
    assert!(report.fixes_recorded >= 50, "{report:?}");
    assert_eq!(report.fixes_without_scan, 0, "every pose_fix message has its scan: {report:?}");
    // The trim keeps messages by log time: the last scan's fix (logged when published, after
    // the scan) may fall just past the cut, so at most one localised scan lacks its message.
    assert!(report.fixes_recorded - recording.fixes.len() <= 1, "{report:?}");
    assert_eq!(report.fixes_reproduced, report.fixes_recorded, "{report:?}");
    assert!(report.mismatches.is_empty(), "{:?}", report.mismatches);
    assert_eq!(report.max_difference, 0.0);
    assert_eq!((report.fixes_without_scan, report.recorded_inconsistent, report.guess_inconsistent), (0, 0, 0), "{report:?}");
    assert!(report.is_exact());
    report
}

#[test]
fn replaying_the_committed_run_reproduces_every_pose_fix_bit_for_bit() {
    assert_exact(TRACE);
}

#[test]
fn replay_is_exact_with_an_unknown_box_in_the_scans_and_a_replan() {
    const BOX: &str = "box-early-perception-9s.mcap";
    assert_exact(BOX);
    // The trace really exercises the obstacle filter (which keeps the previous scan) and the
    // replanner: scans with obstacle points, and a second plan.
    let bytes = std::fs::read(data(BOX)).unwrap();
    let messages: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap()).collect();
    let json = |m: &mcap::Message<'_>| serde_json::from_slice::<serde_json::Value>(&m.data).unwrap();
    let with_obstacles = messages.iter().filter(|m| m.channel.topic == "robot/scan").filter(|m| {
        // Older recordings carry the obstacle points, newer ones their count (the points are on
        // `robot/scan_points`).
        let o = &json(m)["obstacles"];
        o.as_array().map(Vec::len).or(o.as_u64().map(|n| n as usize)).is_some_and(|n| n >= 5)
    }).count();
    let plans = messages.iter().filter(|m| m.channel.topic == "robot/path").count();
    assert!(with_obstacles >= 20, "{with_obstacles} scans with obstacles");
    assert!(plans >= 2, "{plans} plans");
}

#[test]
fn a_fix_one_ulp_off_is_a_mismatch() {
    let mut recording = load(&data(TRACE)).unwrap();
    let scan = recording.scans.iter_mut().filter(|s| s.localized).nth(20).unwrap();
    scan.pose_in_map.x = f64::from_bits(scan.pose_in_map.x.to_bits() + 1);
    let (stamp, pose) = (scan.scan_stamp, scan.pose_in_map);
    recording.fixes.iter_mut().filter(|f| f.scan_stamp == stamp).for_each(|f| f.pose_in_map = pose);
    let report = replay_with_recorded_configs(&recording);
    assert_eq!(report.mismatches.len(), 1, "{report:?}");
    assert_eq!(report.mismatches[0].scan_stamp, stamp);
    assert!(report.max_difference > 0.0 && report.max_difference < 1e-12, "{report:?}");
    assert_eq!(report.fixes_reproduced + 1, report.fixes_recorded);
    assert!(!report.is_exact());
}

#[test]
fn the_command_reports_the_counts_and_fails_on_a_non_mcap_file() {
    let exe = env!("CARGO_BIN_EXE_perception");
    // The recording was made with `--config-dir configs/fast`; its attached configs resolve there.
    let fast = repo_configs_dir().join("fast");
    let out = Command::new(exe).args(["replay", "--json"]).arg(data(TRACE)).arg("--config-dir").arg(&fast).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["fixes_reproduced"], json["fixes_recorded"]);
    assert_eq!(json["mismatches"].as_array().map(Vec::len), Some(0));

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not-a-recording.mcap");
    std::fs::write(&bad, "scan_stamp,x,y\n1,2,3\n").unwrap();
    let out = Command::new(exe).arg("replay").arg(&bad).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("not-a-recording.mcap") && stderr.contains("not an MCAP file"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn other_icp_settings_do_not_reproduce_the_fixes_and_the_command_fails() {
    // The run's perception.toml with fewer ICP iterations, its map path made absolute.
    let dir = tempfile::tempdir().unwrap();
    let fast = repo_configs_dir().join("fast");
    let text = std::fs::read_to_string(fast.join("perception.toml")).unwrap();
    let map = fast.join("../../maps/lab.yaml");
    assert!(text.contains("max_iterations = 30") && text.contains("yaml = \"../../maps/lab.yaml\""));
    let text = text.replace("max_iterations = 30", "max_iterations = 3").replace("yaml = \"../../maps/lab.yaml\"", &format!("yaml = {:?}", map.display().to_string()));
    let config = dir.path().join("perception.toml");
    std::fs::write(&config, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_perception")).arg("replay").arg(data(TRACE)).arg("--config").arg(&config).arg("--config-dir").arg(&fast).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!out.status.success(), "{stdout}");
    assert!(stderr.contains("differs from the recording's configs/perception.toml"), "{stderr}");
    assert!(stderr.contains("not reproduced exactly") && stderr.contains(TRACE), "{stderr}");
    let mismatches: usize = stdout.lines().find_map(|l| l.strip_prefix("mismatches")).and_then(|l| l.split_whitespace().next()).unwrap().parse().unwrap();
    assert!(mismatches > 0, "{stdout}");
}

#[test]
fn bad_files_are_errors_naming_the_file_and_the_fault() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "hello").unwrap();
    let e = load(&text).unwrap_err();
    assert!(matches!(e, ReplayError::Read(RecordingError::NotMcap { .. })) && e.to_string().contains("notes.mcap"), "{e}");

    // Damage inside a complete file (magic at both ends): the chunk's bytes no longer decode.
    let mut bytes = std::fs::read(data(TRACE)).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 4096].fill(0xAB);
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let e = load(&damaged).unwrap_err();
    assert!(matches!(e, ReplayError::Read(RecordingError::Corrupt { .. } | RecordingError::Message { .. })) && e.to_string().contains("damaged.mcap"), "{e}");

    // A real recording without perception's scans (rt-loop alone).
    let e = load(&data("rt-loop-null-5s.mcap")).unwrap_err();
    assert!(matches!(e, ReplayError::MissingTopic { topic: "robot/scan", .. }), "{e}");
    assert!(e.to_string().contains("rt-loop-null-5s.mcap") && e.to_string().contains("robot/scan"), "{e}");

    let e = load(&dir.path().join("absent.mcap")).unwrap_err();
    assert!(matches!(e, ReplayError::Read(RecordingError::Io { .. })) && e.to_string().contains("absent.mcap"), "{e}");
}

/// A recording carries the map perception ran on (`map/*.yaml` + image, as `robot run --record`
/// attaches it): replay uses that one — right after `--perception-map`, and wherever the replay
/// runs — and the attached config's own map path then need not resolve.
#[test]
fn the_attached_map_is_the_one_replayed_on() {
    let mut recording = load(&data(TRACE)).unwrap();
    let nowhere = Path::new("/nonexistent-config-dir/perception.toml");
    assert!(recording.attached_config::<PerceptionConfig>("configs/perception.toml", nowhere).is_err(), "without an attached map the config's map must resolve");
    assert!(recording.attached_map().unwrap().is_none());
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps");
    for file in ["lab-5cm.yaml", "lab-5cm.pgm"] {
        recording.attachments.push((format!("map/{file}"), std::fs::read(maps.join(file)).unwrap()));
    }
    let grid = recording.attached_map().unwrap().expect("the attached map");
    assert_eq!(grid.resolution, 0.05, "the attached 5 cm map, not the config's 1 cm lab");
    let config: Option<PerceptionConfig> = recording.attached_config("configs/perception.toml", nowhere).unwrap();
    assert!(config.is_some());
    // A damaged attached map is an error naming the recording and the attachment.
    recording.attachments.retain(|(name, _)| !name.ends_with(".pgm"));
    let err = recording.attached_map().unwrap_err().to_string();
    assert!(err.contains(TRACE) && err.contains("map/lab-5cm.yaml"), "{err}");
}
