//! Helpers of the console tests: start `robot console` and read its URL, a split map.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use iceoryx2::prelude::*;
use shared_types::map::{save_map, OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

use crate::common::{robot, unique_prefix};

/// A running `robot console`; stopped (SIGTERM, then kill) when dropped.
pub struct Console {
    pub child: Child,
    pub port: u16,
    pub token: Option<String>,
    pub prefix: String,
    pub stdout: Vec<String>,
}

impl Drop for Console {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        for _ in 0..100 {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(30));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `robot --prefix <unique> console --listen LISTEN [--config-dir DIR] EXTRA…` and waits
/// (60 s at most) for its `listening` line and, off loopback, its token URL.
pub fn console_with(listen: &str, config_dir: Option<&Path>, prefix: Option<&str>, extra: &[&str]) -> Console {
    let prefix = prefix.map(str::to_string).unwrap_or_else(|| unique_prefix("console"));
    let mut command = robot();
    command.args(["--prefix", &prefix, "console", "--listen", listen]).args(extra);
    match config_dir {
        Some(dir) => {
            command.arg("--config-dir").arg(dir);
        }
        // No flag: the config directory rule finds `./configs` of the repository.
        None => {
            command.current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."));
        }
    }
    let mut child = command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap();
    let (tx, rx) = mpsc::channel();
    let out = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut stdout = Vec::new();
    let wants_token = !listen.starts_with("127.") && extra.is_empty();
    let mut port = None;
    let mut token = None;
    while port.is_none() || (wants_token && token.is_none()) {
        let line = match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(line) => line,
            Err(_) => {
                let _ = child.kill();
                panic!("robot console printed no URL within 60 s: {stdout:?}");
            }
        };
        if let Some(rest) = line.strip_prefix("console: listening on http://") {
            port = rest.split('/').next().and_then(|a| a.rsplit(':').next()).and_then(|p| p.parse().ok());
        }
        if let Some((_, t)) = line.split_once("#token=") {
            token = Some(t.trim().to_string());
        }
        stdout.push(line);
    }
    Console { child, port: port.unwrap(), token, prefix, stdout }
}

/// [`console_with`] with no extra arguments.
pub fn console(listen: &str, config_dir: Option<&Path>) -> Console {
    console_with(listen, config_dir, None, &[])
}

pub fn node() -> Node<ipc::Service> {
    NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap()
}

/// A config dir whose map is two 2 m × 2 m rooms with no door between them (x < 1.98 m and
/// x ≥ 2.02 m), 2 cm cells, origin (0, 0).
pub fn split_map_configs(dir: &Path) -> PathBuf {
    let mut grid = OccupancyGrid::filled(200, 100, 0.02, Pose2::default(), FREE);
    for ix in 0..200i64 {
        for iy in 0..100i64 {
            if ix == 0 || iy == 0 || ix == 199 || iy == 99 || ix == 99 || ix == 100 {
                grid.set(ix, iy, OCCUPIED);
            }
        }
    }
    let yaml = dir.join("split.yaml");
    save_map(&yaml, &grid).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::fs::copy(repo.join("configs/fast/robot.toml"), dir.join("robot.toml")).unwrap();
    let perception = std::fs::read_to_string(repo.join("configs/fast/perception.toml")).unwrap();
    let replaced = perception.replace("\"../../maps/lab.yaml\"", &format!("{:?}", yaml.to_str().unwrap()));
    assert_ne!(replaced, perception, "configs/fast/perception.toml names its map differently");
    std::fs::write(dir.join("perception.toml"), replaced).unwrap();
    dir.to_path_buf()
}
