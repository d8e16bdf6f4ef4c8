//! The map builder on real logs committed beside this test (`tests/data/slam/`): a fr079 excerpt
//! (SICK, FLASER, gzipped) scored against its ground-truth relations, mines-exp1 (URG-04LX,
//! RAWLASER1 + ODOM) which must close loops and give a map our loader reads, and bad input.

use std::path::{Path, PathBuf};

use perception::slam::input::scans_from_entries;
use perception::slam::metric::{evaluate, read_relations};
use perception::slam::output::{write_outputs, Outputs};
use perception::slam::session::{run_log, SessionError};
use perception::slam::SlamConfig;
use shared_types::carmen_log::read_log_lenient;
use shared_types::map::load_map;
use shared_types::Pose2;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/slam").join(name)
}

const MINES_MOUNT: Pose2 = Pose2::new(0.145, 0.0, 0.0);

#[test]
fn fr079_excerpt_beats_odometry() {
    let log = data("fr079-first300.log.gz");
    let relations = read_relations(&data("fr079-first300.relations")).unwrap();
    let session = run_log(&log, &SlamConfig::default(), Pose2::default(), &mut |_, _| {}).unwrap();
    assert_eq!(session.result.stats.scans, 300);
    assert!(session.bad_lines.is_empty(), "{:?}", session.bad_lines);
    let slam = evaluate(&session.trajectory(), &relations);
    assert_eq!(slam.relations_used, relations.len());
    let parsed = read_log_lenient(&log).unwrap();
    let (scans, _) = scans_from_entries(&parsed.entries, Pose2::default());
    let odometry: Vec<(f64, Pose2)> = scans.iter().map(|s| (s.stamp, s.odom)).collect();
    let odom = evaluate(&odometry, &relations);
    eprintln!("slam {slam:?}\nodometry {odom:?}");
    // The excerpt's relations are short (odometry is decent over them in translation, not in
    // rotation): scan matching must beat it in both, and halve the heading error.
    assert!(slam.trans_mean_m < odom.trans_mean_m && slam.trans_mean_m < 0.04, "slam {slam:?} vs odometry {odom:?}");
    assert!(slam.rot_mean_deg < 0.5 * odom.rot_mean_deg && slam.rot_mean_deg < 0.5, "slam {slam:?} vs odometry {odom:?}");
}

#[test]
fn mines_closes_loops_and_writes_a_map_our_loader_reads() {
    // The same committed copy the driver and ICP tests read (tests/data/README.md).
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/mines-exp1.clf.gz");
    let session = run_log(&log, &SlamConfig::default(), MINES_MOUNT, &mut |_, _| {}).unwrap();
    let stats = session.result.stats;
    assert_eq!(stats.scans, 756);
    assert!(stats.loop_closures >= 1, "{stats:?}");
    assert!(stats.doubtful_scans < 20, "{stats:?}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("map");
    let report = session.report(&log, &SlamConfig::default());
    write_outputs(&out, &Outputs { grid: &session.grid, stamps: &session.stamps, poses: &session.result.poses, closures: &session.result.loop_closures, report: &report }).unwrap();
    let (meta, grid) = load_map(&out.join("map.yaml")).unwrap();
    assert_eq!(meta.resolution, 0.05);
    let (free, occupied, _unknown) = grid.counts();
    assert!(free > 20_000 && occupied > 1_000, "free {free} occupied {occupied}");
    assert_eq!(grid.cells, session.grid.cells, "the saved map reads back as built");
    let trajectory = std::fs::read_to_string(out.join("trajectory.txt")).unwrap();
    let lines: Vec<&str> = trajectory.lines().collect();
    assert_eq!(lines.len(), 756);
    assert!(lines[0].starts_with("212.387282 "), "{}", lines[0]);
    assert_eq!(lines[0].split_whitespace().count(), 4);
    let png = std::fs::read(out.join("map.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["scans"], 756);
    assert!(report["loop_closures"].as_u64().unwrap() >= 1);
    assert!(report["realtime_factor"].as_f64().unwrap() > 0.0);
    let leftovers: Vec<_> = std::fs::read_dir(&out).unwrap().filter_map(Result::ok).filter(|e| e.file_name().to_string_lossy().starts_with('.')).collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn bad_lines_are_skipped_and_reported_with_their_numbers() {
    let parsed = read_log_lenient(&data("fr079-first300.log.gz")).unwrap();
    assert!(parsed.bad_lines.is_empty());
    let text = {
        use std::io::Read as _;
        let mut s = String::new();
        flate2::read::GzDecoder::new(std::fs::File::open(data("fr079-first300.log.gz")).unwrap()).read_to_string(&mut s).unwrap();
        s
    };
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let flaser: Vec<usize> = lines.iter().enumerate().filter(|(_, l)| l.starts_with("FLASER")).map(|(i, _)| i).collect();
    let garbled = flaser[100];
    lines[garbled] = lines[garbled].replacen(" 1.", " x.", 1);
    let last = lines.len() - 1;
    lines[last] = lines[last][..lines[last].len() / 2].to_string();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.log");
    std::fs::write(&file, lines.join("\n")).unwrap();
    let session = run_log(&file, &SlamConfig::default(), Pose2::default(), &mut |_, _| {}).unwrap();
    let numbers: Vec<usize> = session.bad_lines.iter().map(|b| b.line).collect();
    assert!(numbers.contains(&(garbled + 1)), "{:?}", session.bad_lines);
    assert_eq!(*numbers.last().unwrap(), last + 1);
    assert!(session.result.stats.scans >= 298 && session.result.stats.scans < 300);
}

#[test]
fn a_log_without_laser_lines_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("odom.clf");
    std::fs::write(&file, "ODOM 0 0 0 0 0 0 1 h 1\nODOM 0.1 0 0 0 0 0 2 h 2\nFLASER 3 1 2\n").unwrap();
    let err = run_log(&file, &SlamConfig::default(), Pose2::default(), &mut |_, _| {}).unwrap_err();
    assert!(matches!(err, SessionError::NoScans { .. }));
    let text = err.to_string();
    assert!(text.contains("odom.clf") && text.contains("no laser scans") && text.contains("line 3"), "{text}");
    let err = run_log(&dir.path().join("missing.clf"), &SlamConfig::default(), Pose2::default(), &mut |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("missing.clf: cannot read"), "{err}");
}

#[test]
fn an_unwritable_output_is_an_error_and_writes_nothing() {
    let session = run_log(&data("fr079-first300.log.gz"), &SlamConfig::default(), Pose2::default(), &mut |_, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("map");
    let report = serde_json::json!({});
    let err = write_outputs(&out, &Outputs { grid: &session.grid, stamps: &session.stamps, poses: &session.result.poses, closures: &[], report: &report }).unwrap_err();
    assert!(err.to_string().contains("a-file"), "{err}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
