//! A pseudo-terminal in raw mode, and the symlink the driver is pointed at.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::path::{Path, PathBuf};

/// The master side (ours) and a slave fd we keep open, so the master never sees a hang-up while
/// the driver is between opens (Linux returns EIO on the master when no slave is open).
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    slave: OwnedFd,
    slave_path: PathBuf,
}

fn check(ret: libc::c_int, what: &str) -> io::Result<libc::c_int> {
    if ret < 0 {
        let e = io::Error::last_os_error();
        Err(io::Error::new(e.kind(), format!("{what}: {e}")))
    } else {
        Ok(ret)
    }
}

impl Pty {
    /// Opens a new pty: `posix_openpt`, `grantpt`, `unlockpt`, `ptsname_r`; the slave in raw
    /// mode (no echo, no CR/LF translation: bytes pass unchanged, like a USB CDC-ACM device);
    /// the master non-blocking.
    pub fn open() -> io::Result<Pty> {
        // SAFETY: plain libc calls on fds we own; buffers are valid for the lengths passed.
        unsafe {
            let master = check(libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC), "posix_openpt")?;
            let master = OwnedFd::from_raw_fd(master);
            check(libc::grantpt(master.as_raw_fd()), "grantpt")?;
            check(libc::unlockpt(master.as_raw_fd()), "unlockpt")?;
            let mut name = [0 as libc::c_char; 128];
            let r = libc::ptsname_r(master.as_raw_fd(), name.as_mut_ptr(), name.len());
            if r != 0 {
                return Err(io::Error::other(format!("ptsname_r: {}", io::Error::from_raw_os_error(r))));
            }
            let slave_path = PathBuf::from(CStr::from_ptr(name.as_ptr()).to_string_lossy().into_owned());
            let slave = check(libc::open(name.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC), "open pty slave")?;
            let slave = OwnedFd::from_raw_fd(slave);
            let mut t: libc::termios = std::mem::zeroed();
            check(libc::tcgetattr(slave.as_raw_fd(), &mut t), "tcgetattr")?;
            libc::cfmakeraw(&mut t);
            t.c_cflag |= libc::CLOCAL | libc::CREAD;
            check(libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t), "tcsetattr")?;
            let flags = check(libc::fcntl(master.as_raw_fd(), libc::F_GETFL), "fcntl")?;
            check(libc::fcntl(master.as_raw_fd(), libc::F_SETFL, flags | libc::O_NONBLOCK), "fcntl O_NONBLOCK")?;
            Ok(Pty { master, slave, slave_path })
        }
    }

    /// The slave device (`/dev/pts/N`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// Clears TIOCEXCL on the slave: a driver that died while holding the port exclusively would
    /// otherwise lock non-root users out (our own slave fd keeps the tty alive, unlike a real
    /// USB device whose tty goes away with its last fd).
    pub fn clear_exclusive(&self) {
        // SAFETY: TIOCNXCL takes no argument; the fd is ours and open.
        unsafe { libc::ioctl(self.slave.as_raw_fd(), libc::TIOCNXCL) };
    }

    /// The master fd.
    pub fn master_fd(&self) -> RawFd {
        self.master.as_raw_fd()
    }

    /// Non-blocking read from the master; Ok(0) when nothing is there.
    pub fn read(&self, buf: &mut [u8]) -> io::Result<usize> {
        // SAFETY: buf is valid for buf.len() bytes.
        let n = unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(0),
                _ => Err(e),
            };
        }
        Ok(n as usize)
    }

    /// Non-blocking write to the master; returns the bytes taken (0 when the buffer is full).
    pub fn write(&self, buf: &[u8]) -> io::Result<usize> {
        // SAFETY: buf is valid for buf.len() bytes.
        let n = unsafe { libc::write(self.master.as_raw_fd(), buf.as_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(0),
                _ => Err(e),
            };
        }
        Ok(n as usize)
    }

    /// Waits up to `timeout_ms` for input (or room to write, when `want_write`).
    pub fn wait(&self, timeout_ms: i32, want_write: bool) -> io::Result<()> {
        let mut events = libc::POLLIN;
        if want_write {
            events |= libc::POLLOUT;
        }
        let mut pfd = libc::pollfd { fd: self.master.as_raw_fd(), events, revents: 0 };
        // SAFETY: one valid pollfd.
        let r = unsafe { libc::poll(&mut pfd, 1, timeout_ms.max(0)) };
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        Ok(())
    }
}

/// Points `link` at `target`, atomically (a temporary symlink renamed over the old one).
pub fn replace_symlink(target: &Path, link: &Path) -> io::Result<()> {
    let mut tmp = link.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).map_err(|e| io::Error::new(e.kind(), format!("symlink {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, link).map_err(|e| io::Error::new(e.kind(), format!("rename to {}: {e}", link.display())))
}

/// Removes `link` if it is a symlink pointing at `target` (so we never delete someone else's).
pub fn remove_symlink(link: &Path, target: &Path) {
    if std::fs::read_link(link).is_ok_and(|t| t == target) {
        let _ = std::fs::remove_file(link);
    }
}
