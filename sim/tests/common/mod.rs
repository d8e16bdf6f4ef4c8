//! Helpers shared by the sim tests: synthetic worlds and the repository's files.
#![allow(dead_code)]

use std::path::PathBuf;

use shared_types::config::robot::Geometry;
use shared_types::map::{OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;
use sim::world::{Obstacle, Shape, World};

/// The thesis body (robot.toml).
pub fn geometry() -> Geometry {
    Geometry { track_m: 0.37, width_m: 0.45, length_m: 0.43, footprint_center_x_m: 0.0 }
}

/// A free 10 m × 10 m grid at 1 cm with its origin at (−5, −5), plus `walls` as occupied boxes.
pub fn grid(walls: &[(f64, f64, f64, f64)]) -> OccupancyGrid {
    let mut g = OccupancyGrid::filled(1000, 1000, 0.01, Pose2::new(-5.0, -5.0, 0.0), FREE);
    for &(x0, y0, x1, y1) in walls {
        for iy in 0..1000 {
            for ix in 0..1000 {
                let (x, y) = g.cell_center(ix, iy);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    g.set(ix, iy, OCCUPIED);
                }
            }
        }
    }
    g
}

/// A world of `walls` and `obstacles`.
pub fn world(walls: &[(f64, f64, f64, f64)], obstacles: Vec<Obstacle>) -> World {
    World::new(grid(walls), obstacles, &geometry())
}

/// A static obstacle present from t = 0.
pub fn fixed(name: &str, shape: Shape, x: f64, y: f64) -> Obstacle {
    Obstacle { name: name.into(), shape, waypoints: vec![(0.0, x, y)], appear_s: 0.0, disappear_s: f64::INFINITY }
}

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `body` on a thread and fails the test if it does not finish within `secs`.
pub fn with_timeout<F: FnOnce() + Send + 'static>(secs: u64, body: F) {
    let (tx, rx) = std::sync::mpsc::channel();
    let t = std::thread::spawn(move || {
        body();
        let _ = tx.send(());
    });
    match rx.recv_timeout(std::time::Duration::from_secs(secs)) {
        Ok(()) => t.join().unwrap(),
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
            if let Err(p) = t.join() {
                std::panic::resume_unwind(p)
            }
        }
        Err(_) => panic!("test did not finish within {secs} s"),
    }
}

/// A scenario file in `dir` on maps/lab with `extra` appended (TOML), its pty link in `dir`.
pub fn lab_scenario(dir: &std::path::Path, name: &str, extra: &str) -> PathBuf {
    let repo = repo();
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "map = \"{}\"\nrobot = \"{}\"\nstart = {{ x = 0.5, y = 1.0, theta = 0.7853981633974483 }}\ngoal = {{ x = 2.0, y = 4.0, theta = 0.0 }}\n{extra}\n[emulator]\nlink_path = \"{}\"\n",
        repo.join("maps/lab.yaml").display(),
        repo.join("configs/robot.toml").display(),
        dir.join(format!("{name}-lidar")).display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The `sim` binary running a scenario; SIGTERM then SIGKILL on drop.
pub struct SimProcess {
    pub child: std::process::Child,
    pub lidar: PathBuf,
}

impl SimProcess {
    /// Starts `sim --scenario <path> --prefix <prefix>` and waits (≤ 60 s) for its ready line.
    pub fn start(scenario: &std::path::Path, prefix: &str) -> SimProcess {
        SimProcess::start_with(scenario, prefix, &[])
    }

    /// As [`SimProcess::start`], with extra arguments.
    pub fn start_with(scenario: &std::path::Path, prefix: &str, extra: &[&std::ffi::OsStr]) -> SimProcess {
        use std::io::BufRead as _;
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sim"))
            .arg("--scenario")
            .arg(scenario)
            .args(["--prefix", prefix])
            .args(extra)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let line = rx.recv_timeout(std::time::Duration::from_secs(60)).expect("no ready line within 60 s");
        let lidar = line.strip_prefix("sim: ready lidar=").unwrap_or_else(|| panic!("unexpected first line `{line}`"));
        SimProcess { child, lidar: PathBuf::from(lidar) }
    }

    /// Sends SIGTERM and waits (≤ 10 s) for the exit status.
    pub fn terminate(&mut self) -> std::process::ExitStatus {
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(std::time::Instant::now() < deadline, "sim did not stop within 10 s of SIGTERM");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
}

impl Drop for SimProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
