//! A pseudo-terminal in raw mode, and the symlink the driver is pointed at.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::path::{Path, PathBuf};

/// The master side (ours) and a slave fd we keep open, so the master never sees a hang-up while
/// the driver is between opens (Linux returns EIO on the master when no slave is open).
///
/// Because our own slave fd keeps the tty alive, the kernel would go on buffering scans for a
/// driver that died, and hand them to the next one that opens (serialport does not `tcflush` on
/// open on Linux). A real USB device's tty goes away with its last fd. So an inotify watch on the
/// slave counts the clients' opens and closes ([`Pty::clients`]); the serving loop empties the
/// tty while nobody holds it ([`Pty::flush_input`]).
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    slave: OwnedFd,
    slave_path: PathBuf,
    /// inotify fd watching the slave's opens and closes (None if inotify is unavailable).
    watch: Option<OwnedFd>,
    /// Open client fds on the slave, from the watch (ours excluded: opened before the watch).
    clients: i64,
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
            let watch = watch_opens(name.as_ptr());
            Ok(Pty { master, slave, slave_path, watch, clients: 0 })
        }
    }

    /// How many client fds hold the slave open now (opens minus closes seen by the watch;
    /// without inotify, always 1: every byte is kept for a reader that may be there).
    pub fn clients(&mut self) -> i64 {
        let Some(watch) = &self.watch else { return 1 };
        let mut buf = [0u8; 1024];
        loop {
            // SAFETY: buf is valid for buf.len() bytes; the fd is non-blocking.
            let n = unsafe { libc::read(watch.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if n <= 0 {
                break;
            }
            // Each event: wd (i32), mask (u32), cookie (u32), len (u32), then `len` name bytes
            // (none for a watch on a file).
            let mut at = 0;
            while at + 16 <= n as usize {
                let field = |i: usize| u32::from_ne_bytes([buf[at + i], buf[at + i + 1], buf[at + i + 2], buf[at + i + 3]]);
                let (mask, len) = (field(4), field(12) as usize);
                if mask & libc::IN_OPEN != 0 {
                    self.clients += 1;
                }
                if mask & (libc::IN_CLOSE_WRITE | libc::IN_CLOSE_NOWRITE) != 0 {
                    self.clients = (self.clients - 1).max(0);
                }
                at += 16 + len;
            }
        }
        self.clients
    }

    /// Bytes written by us and not yet read by a client (the tty's input queue, `FIONREAD`).
    pub fn unread(&self) -> usize {
        let mut n: libc::c_int = 0;
        // SAFETY: FIONREAD writes one c_int; the fd is ours and open.
        let r = unsafe { libc::ioctl(self.slave.as_raw_fd(), libc::FIONREAD, &mut n) };
        if r < 0 {
            0
        } else {
            n.max(0) as usize
        }
    }

    /// Discards what the tty holds for the reader (`tcflush(TCIFLUSH)` on the slave: the line
    /// discipline's buffer and the pending flip buffers), as a closed USB tty would have.
    pub fn flush_input(&self) {
        // SAFETY: plain ioctl on our open fd.
        unsafe { libc::tcflush(self.slave.as_raw_fd(), libc::TCIFLUSH) };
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

/// An inotify watch for opens and closes of the tty at `path` (None when inotify fails: then the
/// emulator keeps all output, as before the watch existed).
///
/// # Safety
/// `path` is a NUL-terminated C string.
unsafe fn watch_opens(path: *const libc::c_char) -> Option<OwnedFd> {
    // SAFETY: plain libc calls; path is valid per the contract.
    unsafe {
        let fd = libc::inotify_init1(libc::IN_NONBLOCK | libc::IN_CLOEXEC);
        if fd < 0 {
            return None;
        }
        let fd = OwnedFd::from_raw_fd(fd);
        let mask = libc::IN_OPEN | libc::IN_CLOSE_WRITE | libc::IN_CLOSE_NOWRITE;
        (libc::inotify_add_watch(fd.as_raw_fd(), path, mask) >= 0).then_some(fd)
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
