//! `perception bench global` end to end on a committed 3-scan `sim dataset` log of the Nav2 depot
//! (`tests/data/global_depot.clf`): the JSON carries the issue's fields and every scan is counted
//! once; a log without scans is a clear error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

fn bench(log: &Path) -> std::process::Output {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    Command::new(env!("CARGO_BIN_EXE_perception"))
        .current_dir(&repo)
        .args(["bench", "global", "--map", "maps/nav2-depot.yaml", "--json", "--log"])
        .arg(log)
        .output()
        .unwrap()
}

#[test]
fn bench_global_reports_the_issue_fields() {
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/global_depot.clf");
    let out = bench(&log);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["scans", "success", "wrong", "ambiguous", "median_ms", "p99_ms"] {
        assert!(report.get(key).is_some(), "no `{key}` in {report}");
    }
    assert_eq!(report["scans"], 3);
    let counted: u64 = ["success", "wrong", "ambiguous", "rejected"].iter().map(|k| report[k].as_u64().unwrap()).sum();
    assert_eq!(counted, 3, "{report}");
    assert_eq!(report["wrong"], 0, "{report}");
    assert!(report["median_ms"].as_f64().unwrap() > 0.0, "{report}");
}

#[test]
fn bench_global_without_scans_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("empty.clf");
    std::fs::write(&log, "# nothing\n").unwrap();
    let out = bench(&log);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no laser scans"), "{stderr}");
}
