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
        // A bound, in case the test dies before its SIGINT: the drive takes ~67 s, and up to
        // about twice that on a loaded machine (the script waits out every stop).
        .args(["--duration", "400"])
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

/// Ignored until session 13: one debug pass in three or four put more than 2 % of the built
/// occupied cells in true free space. Two causes (ARCHITECTURE.md, map builder): the figure
/// counted a cell a true wall face halves by its centre's rounding, and the builder's
/// millimetre rounds could walk off (one drive 6.1 %). Session 13, four debug passes with both
/// mended: 0.20 / 1.06 / 0.68 / 0.76 % (by the centre 1.2–2.2 %), coverage 96.3–97.6 %, the run
/// on the built map 6.6–7.0 mm, 0.48–0.50°, no collision; each pass about 3 minutes.
#[test]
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
    let teleop = robot(&["--prefix", &prefix, "teleop", "--script", script.to_str().unwrap(), "--reset-heartbeat-faults"], Duration::from_secs(360));
    let said = String::from_utf8_lossy(&teleop.stdout).into_owned() + &String::from_utf8_lossy(&teleop.stderr);
    assert!(said.contains("teleop script done"), "{said}");
    // The driver's closing line counts the times rt-loop left Manual (a starved driver's
    // deadman, a blind stand, a heartbeat fault) and the driver resumed where the script was.
    eprintln!("teleop: {}", said.trim());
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
    let report = json(&robot(&["map", "build", mcap.to_str().unwrap(), "-o", built.to_str().unwrap(), "--resolution", "0.02", "--json"], Duration::from_secs(300)));
    eprintln!("build: {} scans, {} loop closures", report["scans"], report["loop_closures"]);
    assert!(f(&report, "scans") > 400.0, "{report:#}");
    // The whole route was driven: the drive ends by the shelf in the north-west (the script's
    // end, on every complete drive 0.81-0.87, 4.31-4.32), not somewhere on the way.
    let trajectory = std::fs::read_to_string(built.join("trajectory.txt")).unwrap();
    let end: Vec<f64> = trajectory.lines().last().unwrap().split_whitespace().skip(1).take(2).map(|v| v.parse().unwrap()).collect();
    assert!((end[0] - 0.85).hypot(end[1] - 4.32) < 0.25, "the drive ended at ({:.2}, {:.2}), not at the route's end (0.85, 4.32)", end[0], end[1]);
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
    // A built cell lies in true free space when most of its area does (`occupied_in_free`); the
    // figure by its centre alone (`occupied_centre_in_free`, printed above) also counts the cells
    // a true wall face halves, by the grids' phase (perception/src/slam/compare.rs).
    assert!(f(&c, "occupied_in_free") <= 0.02, "built occupied cells in true free space: {c}");
}
