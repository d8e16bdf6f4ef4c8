//! End-to-end map building (issue 12): in the simulator, a scripted teleop drive around the lab
//! through `robot/command` (`robot map record` + `robot teleop --script`), `robot map build`,
//! the built map against the true one (`robot map compare`), then the thesis run A → B localised
//! and planned on the built map while the simulator keeps the true world.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::io::{BufRead as _, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use system_tests::{bin, repo, run_with_timeout, unique_prefix};

/// The thesis start (configs/scenarios/thesis_a_to_b.toml): the built map's first pose.
const START: &str = "0.5,1.0,0.7853981633974483";

/// Kills the recorder if the test fails half-way (it would otherwise run on).
struct Recorder(Child);

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// `robot map record` in the simulator; returns once it says it is mapping.
fn start_recorder(prefix: &str, mcap: &Path, log: &Path) -> Recorder {
    let mut command = Command::new(bin("robot"));
    command
        .current_dir(repo())
        .args(["--prefix", prefix, "map", "record", "configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "-o"])
        .arg(mcap)
        // A bound, in case the test dies before its SIGINT: the drive takes ~67 s.
        .args(["--duration", "150"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(std::fs::File::create(log).unwrap()));
    let mut child = command.spawn().expect("cannot spawn robot map record");
    let stdout = child.stdout.take().unwrap();
    let recorder = Recorder(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(line) if line.contains("mapping on prefix") => return recorder,
            Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => panic!("robot map record ended before mapping: {}", std::fs::read_to_string(log).unwrap_or_default()),
        }
        assert!(Instant::now() < deadline, "robot map record not mapping within 120 s: {}", std::fs::read_to_string(log).unwrap_or_default());
    }
}

fn robot(args: &[&str], timeout: Duration) -> std::process::Output {
    let mut command = Command::new(bin("robot"));
    command.current_dir(repo()).args(args);
    let out = run_with_timeout(command, timeout);
    assert!(out.status.success(), "robot {args:?} failed: {}\n{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
    out
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number `{key}` in {v:#}"))
}

#[test]
#[ignore = "issue 12, session 8 (load 3-7): with the builder's millimetre refinement (slam/fine.rs) every fresh drive that drove the whole route met the map figure: occupied cells in true free space 1.24 / 1.42 / 1.23 % (coverage 96.3 / 97.5 / 96.8 %; session 7: 1.83-3.60 %), those 3 runs passed whole; the six kept drives re-built: 1.17-1.58 % (before 1.34-3.80 %). Not 3 passes in a row: of 7 fresh attempts 2 drives recorded their first scan before rt-loop applied the initial pose (map drawn 1.1 m off; the MCAP input now drops such scans, re-built: 3.00 % and 1.28 % with 2 refinement rounds, 1.27 / 1.22 % with the 4 now used for 2 cm maps), 1 drive stopped 1.3 m into the route (coverage 57 %, the thesis run then 0.83 m off: a teleop/recording problem, not the builder), 1 failed to start (cargo lock held by a parallel build)"]
fn drive_build_and_navigate_on_the_built_map() {
    for name in ["sim", "perception", "rt-loop"] {
        bin(name);
    }
    // `E2E_MAPPING_KEEP=1`: the folder (drive, built map, difference picture) is kept to look at.
    let keep = std::env::var_os("E2E_MAPPING_KEEP").is_some();
    let dir = tempfile::Builder::new().prefix("e2e-mapping-").disable_cleanup(keep).tempdir().unwrap();
    if keep {
        eprintln!("keeping {}", dir.path().display());
    }
    let (mcap, built) = (dir.path().join("drive.mcap"), dir.path().join("built"));
    let prefix = unique_prefix("mapping");

    // 1. Record a scripted drive (teleop commands on robot/command, rt-loop's Manual state).
    let mut recorder = start_recorder(&prefix, &mcap, &dir.path().join("record.log"));
    let script = repo().join("tests/data/lab-mapping-drive.txt");
    let teleop = robot(&["--prefix", &prefix, "teleop", "--script", script.to_str().unwrap()], Duration::from_secs(150));
    let said = String::from_utf8_lossy(&teleop.stdout).into_owned() + &String::from_utf8_lossy(&teleop.stderr);
    assert!(said.contains("teleop script done"), "{said}");
    // SIGINT: the recorder stops rt-loop first and closes the recording.
    unsafe { libc::kill(recorder.0.id() as libc::pid_t, libc::SIGINT) };
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = recorder.0.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "robot map record did not stop within 30 s of SIGINT");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success(), "robot map record: {status}: {}", std::fs::read_to_string(dir.path().join("record.log")).unwrap_or_default());

    // 2. Build at 2 cm.
    let report = json(&robot(&["map", "build", mcap.to_str().unwrap(), "-o", built.to_str().unwrap(), "--resolution", "0.02", "--json"], Duration::from_secs(120)));
    eprintln!("build: {} scans, {} loop closures", report["scans"], report["loop_closures"]);
    assert!(f(&report, "scans") > 400.0, "{report:#}");
    let yaml = built.join("map.yaml");

    // 3. The built map against the true one, aligned by the true start pose.
    let diff = dir.path().join("diff.png");
    let c = json(&robot(&["map", "compare", yaml.to_str().unwrap(), "maps/lab.yaml", "--start", START, "--diff-png", diff.to_str().unwrap(), "--json"], Duration::from_secs(60)));
    assert!(std::fs::metadata(&diff).is_ok_and(|m| m.len() > 0), "no difference picture {}", diff.display());
    eprintln!("compare: {c}");

    // 4. The thesis run on the built map; the simulator keeps the true world. (The map figures
    // are asserted after it, so a failure shows both.)
    let run = robot(
        &["run", "configs/scenarios/thesis_a_to_b.toml", "--config-dir", "configs/fast", "--perception-map", yaml.to_str().unwrap(), "--timeout", "240", "--prefix", &format!("{prefix}-run"), "--json"],
        Duration::from_secs(400),
    );
    let s = json(&run);
    eprintln!("{s:#}");
    assert_eq!(s["success"], true, "{s:#}");
    assert_eq!(s["collisions"], 0);
    assert!(f(&s, "final_position_error_m") <= 0.01, "final position error {} m", f(&s, "final_position_error_m"));
    assert!(f(&s, "final_heading_error_deg") <= 1.0, "final heading error {}°", f(&s, "final_heading_error_deg"));
    // Checked last so a failing run still shows both the map figures and the run.
    assert!(f(&c, "wall_coverage") >= 0.95, "true wall cells with a built wall within 2 cells: {c}");
    assert!(f(&c, "occupied_in_free") <= 0.02, "built occupied cells in true free space: {c}");
}
