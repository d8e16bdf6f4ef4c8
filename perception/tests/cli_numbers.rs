//! `perception bench plan` on a map whose origin puts the room at negative coordinates, with the
//! start and goal typed as negative lists (`--start -2.5,-4.0`), against the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::Path;
use std::process::Command;

#[test]
fn bench_plan_takes_negative_start_and_goal() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    // The lab map (origin (−0.1, −0.1)) moved by (−3, −5) m: its thesis start (0.5, 1.0) and goal (2.0, 4.0) become
    // (−2.5, −4.0) and (−1.0, −1.0).
    let text = std::fs::read_to_string(repo.join("maps/lab.yaml")).unwrap();
    let image = repo.join("maps/lab.pgm").canonicalize().unwrap();
    let moved: String = text
        .lines()
        .map(|l| match l.split_once(':').map(|(k, _)| k.trim()) {
            Some("image") => format!("image: {}", image.display()),
            Some("origin") => "origin: [-3.1, -5.1, 0.0]".to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let map = dir.path().join("lab-moved.yaml");
    std::fs::write(&map, moved).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_perception"))
        .args(["bench", "plan", "--map"])
        .arg(&map)
        .args(["--start", "-2.5,-4.0", "--goal", "-1.0,-1.0", "--repeat", "1", "--json", "--config-dir"])
        .arg(repo.join("configs"))
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    let length = json["path_length_m"].as_f64().unwrap_or_else(|| panic!("no path_length_m: {json:#}"));
    // Furniture blocks the straight line (3.35 m): the path is longer, and a path at all.
    assert!(length > 3.35, "{json:#}");
}
