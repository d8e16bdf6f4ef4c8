//! The child processes `robot run` starts: spawn, wait for the ready line, watch, stop in order.
//!
//! Each child's stdout is read line by line on its own thread (so a chatty child never blocks on a
//! full pipe) and both stdout and stderr go to a log file per child; the ready line a child prints
//! on stdout once it serves (`sim: ready lidar=…`, `perception: ready`, `rt-loop: ready`) is
//! handed to the launcher.

use std::ffi::OsString;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

/// A running child process.
pub struct ChildProc {
    /// Short name for messages (`sim`, `perception`, `rt-loop`).
    pub name: &'static str,
    program: PathBuf,
    args: Vec<OsString>,
    log_path: PathBuf,
    child: Child,
    lines: Receiver<String>,
}

impl ChildProc {
    /// Starts `program args…`, logging its output to `log_dir/<name>.log`.
    pub fn spawn(name: &'static str, program: &Path, args: Vec<OsString>, log_dir: &Path) -> Result<ChildProc> {
        let log_path = log_dir.join(format!("{name}.log"));
        let log = File::options().create(true).append(true).open(&log_path).with_context(|| format!("cannot open {}", log_path.display()))?;
        let err_log = log.try_clone()?;
        let mut child = std::process::Command::new(program)
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(err_log))
            .spawn()
            .with_context(|| format!("cannot start {name} ({})", program.display()))?;
        let stdout = child.stdout.take().context("child stdout")?;
        let (tx, lines) = mpsc::channel();
        let mut log_out = log;
        std::thread::Builder::new().name(format!("{name}-stdout")).spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let _ = writeln!(log_out, "{line}");
                if tx.send(line).is_err() {
                    // Nobody listens any more; keep draining into the log.
                }
            }
        })?;
        Ok(ChildProc { name, program: program.to_path_buf(), args, log_path, child, lines })
    }

    /// Starts the same program with the same arguments again (after it died).
    pub fn respawn(&mut self, log_dir: &Path) -> Result<()> {
        let fresh = ChildProc::spawn(self.name, &self.program, self.args.clone(), log_dir)?;
        *self = fresh;
        Ok(())
    }

    /// Waits until the child prints a stdout line starting with `ready_prefix`; returns the line.
    pub fn wait_ready(&mut self, ready_prefix: &str, timeout: Duration) -> Result<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left.min(Duration::from_millis(100))) {
                Ok(line) if line.starts_with(ready_prefix) => return Ok(line),
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    let status = self.child.wait()?;
                    bail!("{} exited before it was ready ({}){}", self.name, describe(status), self.log_tail());
                }
            }
            if let Some(status) = self.child.try_wait()? {
                bail!("{} exited before it was ready ({}){}", self.name, describe(status), self.log_tail());
            }
            if Instant::now() >= deadline {
                bail!("{} was not ready within {:.0} s{}", self.name, timeout.as_secs_f64(), self.log_tail());
            }
        }
    }

    /// The exit status if the child has exited.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// SIGTERM, then SIGKILL after `grace`; returns how it ended.
    pub fn terminate(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(status) = self.exited() {
            return Some(status);
        }
        signal(self.child.id(), libc::SIGTERM);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Some(status) = self.exited() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    /// The last lines of the child's log, for error messages.
    pub fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log_path).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n  ");
        format!("\n  (log {}):\n  {tail}", self.log_path.display())
    }
}

impl Drop for ChildProc {
    fn drop(&mut self) {
        self.terminate(Duration::from_secs(2));
    }
}

/// Sends `sig` to `pid`.
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) with a pid we spawned; no memory is touched.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// "exit status 3" / "killed by signal 9".
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown exit".into(),
    }
}
