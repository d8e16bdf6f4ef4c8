//! Helpers for the emulator tests: a watchdog and a raw SCIP client on the pty.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::Path;
use std::time::{Duration, Instant};

/// Runs `body` on a thread and fails the test if it does not finish within `secs`.
pub fn with_timeout<F: FnOnce() + Send + 'static>(secs: u64, body: F) {
    let (tx, rx) = std::sync::mpsc::channel();
    let t = std::thread::spawn(move || {
        body();
        let _ = tx.send(());
    });
    match rx.recv_timeout(Duration::from_secs(secs)) {
        Ok(()) => t.join().unwrap(),
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
            if let Err(p) = t.join() {
                std::panic::resume_unwind(p)
            }
        }
        Err(_) => panic!("test did not finish within {secs} s"),
    }
}

/// A raw client on the pty: writes request lines, reads bytes with a deadline.
pub struct Client {
    file: std::fs::File,
}

impl Client {
    pub fn open(path: &Path) -> Client {
        let file = std::fs::OpenOptions::new().read(true).write(true).open(path).unwrap();
        Client { file }
    }

    pub fn send(&mut self, bytes: &[u8]) {
        self.file.write_all(bytes).unwrap();
    }

    /// Reads until `done(bytes so far)` or the deadline; returns what was read.
    pub fn read_until(&mut self, timeout: Duration, mut done: impl FnMut(&[u8]) -> bool) -> Vec<u8> {
        let deadline = Instant::now() + timeout;
        let mut got = Vec::new();
        let mut buf = [0u8; 4096];
        while !done(&got) {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            let mut pfd = libc::pollfd { fd: self.file.as_raw_fd(), events: libc::POLLIN, revents: 0 };
            let r = unsafe { libc::poll(&mut pfd, 1, left.as_millis().max(1) as i32) };
            if r <= 0 {
                continue;
            }
            match self.file.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
        got
    }

    /// Sends `request` and reads one whole reply (up to its empty line).
    pub fn request(&mut self, request: &[u8]) -> Vec<u8> {
        self.send(request);
        self.read_until(Duration::from_secs(2), |b| b.ends_with(b"\n\n"))
    }
}

/// A unique symlink path in a temp dir (kept alive by the returned guard).
pub fn link_path(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    (dir, path)
}
