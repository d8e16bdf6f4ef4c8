//! `[threads]` of perception.toml (issue #17) against the real binary: the global search thread
//! of a running `perception run` may run only on `search_cores`, every other thread (main, lidar
//! driver, any iceoryx2 starts) only on `cores`, read back from `/proc/PID/task/*/status`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed step is a failed test

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn cpus_allowed(status: &str) -> String {
    status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).unwrap().trim().to_string()
}

#[test]
fn every_perception_thread_runs_on_the_configured_cores() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mine = cpus_allowed(&std::fs::read_to_string("/proc/self/status").unwrap());
    // The first and last CPU this test may use (a list like "0-1" or "0,2-3"): ones the binary
    // may use too (the same on a 1-CPU machine).
    let cpu: usize = mine.rsplit([',', '-']).next().unwrap().parse().unwrap();
    let search: usize = mine.split([',', '-']).next().unwrap().parse().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(configs.join("perception.toml")).unwrap();
    assert!(text.contains("\ncores = [1]") && text.contains("\nsearch_cores = [0]"), "shipped: the cycle's core 1, the search on 0");
    let map = configs.join("../maps/lab.yaml").canonicalize().unwrap();
    let text = text.replace("\ncores = [1]", &format!("\ncores = [{cpu}]")).replace("\nsearch_cores = [0]", &format!("\nsearch_cores = [{search}]")).replace("yaml = \"../maps/lab.yaml\"", &format!("yaml = {:?}", map.display().to_string()));
    std::fs::write(dir.path().join("perception.toml"), text).unwrap();
    std::fs::copy(configs.join("robot.toml"), dir.path().join("robot.toml")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_perception"))
        .args(["run", "--config-dir"])
        .arg(dir.path())
        .arg("--device")
        .arg(dir.path().join("no-lidar"))
        .args(["--prefix", &format!("perc_threads_{}", std::process::id())])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tasks = format!("/proc/{}/task", child.id());
    // Wait (bounded) for the lidar and global-search threads: then all threads exist.
    let end = Instant::now() + Duration::from_secs(60);
    let threads = loop {
        let threads: Vec<(String, String)> = std::fs::read_dir(&tasks)
            .map(|d| {
                d.filter_map(|t| {
                    let t = t.ok()?.path();
                    Some((std::fs::read_to_string(t.join("comm")).ok()?.trim().to_string(), cpus_allowed(&std::fs::read_to_string(t.join("status")).ok()?)))
                })
                .collect()
            })
            .unwrap_or_default();
        let has = |n: &str| threads.iter().any(|(c, _)| c == n);
        if has("lidar") && has("relocalise") {
            break threads;
        }
        if Instant::now() > end || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!("perception's threads did not all start: {threads:?}\n{}", String::from_utf8_lossy(&out.stderr));
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    // SAFETY: plain kill(2) of our child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let end = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    assert!(threads.len() >= 3, "{threads:?}");
    for (name, allowed) in &threads {
        let want = if name == "relocalise" { search } else { cpu };
        assert_eq!(allowed, &want.to_string(), "thread {name} of {threads:?}\n{}", String::from_utf8_lossy(&out.stderr));
    }
}
