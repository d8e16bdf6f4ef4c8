//! `[realtime] relay_core` (issue #17): the relay thread is pinned to that core, not the
//! cycle's, and without the key to the cycle's `core` as before. Read back from the kernel
//! (`/proc/self/task/*/status`), with the real loop's configure (null motor backend, real-time
//! setup best effort, no memory lock).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use rt_loop::{Options, RtLoop};
use shared_types::config::rt_loop::MotorBackend;
use shared_types::config::{self, repo_configs_dir, RtLoopConfig};

fn allowed_cpus() -> Vec<usize> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    parse_list(status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).unwrap().trim())
}

/// "0-2,5" → [0, 1, 2, 5].
fn parse_list(text: &str) -> Vec<usize> {
    let mut out = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => out.extend(a.parse::<usize>().unwrap()..=b.parse().unwrap()),
            None => out.push(part.parse().unwrap()),
        }
    }
    out
}

/// The CPUs the thread named `rt-loop-relay` may run on.
fn relay_cpus() -> Vec<usize> {
    for task in std::fs::read_dir("/proc/self/task").unwrap() {
        let dir = task.unwrap().path();
        if std::fs::read_to_string(dir.join("comm")).unwrap_or_default().trim() == "rt-loop-relay" {
            let status = std::fs::read_to_string(dir.join("status")).unwrap();
            return parse_list(status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).unwrap().trim());
        }
    }
    panic!("no rt-loop-relay thread");
}

fn configure(prefix: &str, cycle_core: usize, relay_core: Option<usize>) -> RtLoop {
    let mut config: RtLoopConfig = config::load(&repo_configs_dir().join("rt-loop.toml")).unwrap();
    config.realtime.core = cycle_core;
    config.realtime.relay_core = relay_core;
    config.realtime.lock_memory = false;
    config.realtime.cpu_dma_latency = false;
    let robot = config::load(&repo_configs_dir().join("robot.toml")).unwrap();
    let opts = Options { config, robot, prefix: prefix.to_string(), motor: Some(MotorBackend::Null), realtime: true, require_rt: false };
    RtLoop::configure(&opts).unwrap()
}

#[test]
fn the_relay_runs_on_relay_core_and_on_the_cycles_core_without_it() {
    let cpus = allowed_cpus();
    let (first, last) = (cpus[0], *cpus.last().unwrap());
    // Configure on a thread of its own: the real-time setup pins (and may raise) the caller.
    std::thread::spawn(move || {
        let mut rt = configure(&format!("rt_relay_core_a_{}", std::process::id()), last, Some(first));
        assert_eq!(relay_cpus(), vec![first], "relay_core = {first}, cycle core {last}");
        rt.finish();
        drop(rt);
        let mut rt = configure(&format!("rt_relay_core_b_{}", std::process::id()), last, None);
        assert_eq!(relay_cpus(), vec![last], "no relay_core: the cycle's core {last}");
        rt.finish();
    })
    .join()
    .unwrap();
}
