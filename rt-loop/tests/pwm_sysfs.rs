//! The `pwm-sysfs` backend against a fake sysfs tree in a temp dir. Plain files keep every write
//! (the backend never seeks, as sysfs attributes ignore the offset), and inotify gives the order
//! across files, so the test sees the exact write sequence.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (developers' guide)

use std::collections::HashMap;
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

use rt_loop::motor::{OpenError, PwmSysfs};
use shared_types::config::rt_loop::PwmSysfs as PwmConfig;

const ATTRS: [&str; 4] = ["period", "duty_cycle", "polarity", "enable"];

fn make_channel(chip: &Path, channel: u32) {
    let dir = chip.join(format!("pwm{channel}"));
    std::fs::create_dir_all(&dir).unwrap();
    for a in ATTRS {
        std::fs::write(dir.join(a), "").unwrap();
    }
}

fn config(root: &Path, inverted: bool) -> PwmConfig {
    PwmConfig { sysfs_root: root.to_path_buf(), chip: 0, left_channel: 0, right_channel: 1, period_ns: 50_000, inverted }
}

/// Watches the channel directories; `take` returns the writes since the last call, in order, as
/// ("pwmM/attr", value).
struct Journal {
    fd: i32,
    dirs: HashMap<i32, String>,
    read_lines: HashMap<String, usize>,
    chip: PathBuf,
}

impl Journal {
    fn new(chip: &Path, channels: &[u32]) -> Journal {
        // SAFETY: plain syscalls on a fresh descriptor.
        let fd = unsafe { libc::inotify_init1(libc::IN_NONBLOCK) };
        assert!(fd >= 0);
        let mut dirs = HashMap::new();
        for ch in channels {
            let name = format!("pwm{ch}");
            let path = CString::new(chip.join(&name).as_os_str().as_bytes()).unwrap();
            let wd = unsafe { libc::inotify_add_watch(fd, path.as_ptr(), libc::IN_MODIFY) };
            assert!(wd >= 0);
            dirs.insert(wd, name);
        }
        Journal { fd, dirs, read_lines: HashMap::new(), chip: chip.to_path_buf() }
    }

    fn take(&mut self) -> Vec<(String, String)> {
        let mut buf = [0u8; 65536];
        let n = unsafe { libc::read(self.fd, buf.as_mut_ptr().cast(), buf.len()) };
        let mut out = Vec::new();
        let mut off = 0usize;
        while n > 0 && off < n as usize {
            let ev: libc::inotify_event = unsafe { std::ptr::read_unaligned(buf.as_ptr().add(off).cast()) };
            let name_bytes = &buf[off + std::mem::size_of::<libc::inotify_event>()..][..ev.len as usize];
            let name = String::from_utf8_lossy(name_bytes).trim_end_matches('\0').to_string();
            let file = format!("{}/{name}", self.dirs[&ev.wd]);
            // The next unread line of that file is what this write put there.
            let text = std::fs::read_to_string(self.chip.join(&file)).unwrap();
            let seen = self.read_lines.entry(file.clone()).or_insert(0);
            let value = text.lines().nth(*seen).unwrap_or_else(|| panic!("{file}: no line {seen} in {text:?}")).to_string();
            *seen += 1;
            out.push((file, value));
            off += std::mem::size_of::<libc::inotify_event>() + ev.len as usize;
        }
        out
    }
}

fn seq(items: &[(&str, &str)]) -> Vec<(String, String)> {
    items.iter().map(|(f, v)| (f.to_string(), v.to_string())).collect()
}

#[test]
fn exact_write_sequence_setup_change_only_and_shutdown() {
    let root = tempfile::tempdir().unwrap();
    let chip = root.path().join("pwmchip0");
    make_channel(&chip, 0);
    make_channel(&chip, 1);
    std::fs::write(chip.join("export"), "").unwrap();
    let mut journal = Journal::new(&chip, &[0, 1]);

    let mut pwm = PwmSysfs::open(&config(root.path(), false)).unwrap();
    let setup = |ch: &'static str| {
        [
            (ch, "enable", "0"), (ch, "duty_cycle", "0"), (ch, "period", "50000"),
            (ch, "polarity", "normal"), (ch, "duty_cycle", "25000"), (ch, "enable", "1"),
        ]
        .map(|(c, a, v)| (format!("{c}/{a}"), v.to_string()))
    };
    let mut expected: Vec<(String, String)> = setup("pwm0").to_vec();
    expected.extend(setup("pwm1"));
    assert_eq!(journal.take(), expected);
    assert_eq!(std::fs::read_to_string(chip.join("export")).unwrap(), "", "already exported: no export write");

    pwm.write(0.5, 0.5).unwrap();
    assert_eq!(journal.take(), vec![], "unchanged duties are not written");
    pwm.write(0.4, 0.6).unwrap();
    assert_eq!(journal.take(), seq(&[("pwm0/duty_cycle", "20000"), ("pwm1/duty_cycle", "30000")]));
    pwm.write(0.4, 0.6).unwrap();
    pwm.write(0.4, 0.6).unwrap();
    assert_eq!(journal.take(), vec![]);
    pwm.write(0.4, 0.55).unwrap();
    assert_eq!(journal.take(), seq(&[("pwm1/duty_cycle", "27500")]));

    pwm.shutdown().unwrap();
    assert_eq!(
        journal.take(),
        seq(&[("pwm0/duty_cycle", "25000"), ("pwm0/enable", "0"), ("pwm1/duty_cycle", "25000"), ("pwm1/enable", "0")])
    );
    drop(pwm);
    assert_eq!(journal.take(), vec![], "shutdown is idempotent; drop writes nothing more");
}

#[test]
fn exports_missing_channels_and_sets_inverted_polarity() {
    let root = tempfile::tempdir().unwrap();
    let chip = root.path().join("pwmchip0");
    std::fs::create_dir_all(&chip).unwrap();
    std::fs::write(chip.join("export"), "").unwrap();
    // Plays the kernel: a channel directory appears after its number is written to `export`.
    let kernel = {
        let chip = chip.clone();
        std::thread::spawn(move || {
            for _ in 0..500 {
                let text = std::fs::read_to_string(chip.join("export")).unwrap();
                for line in text.lines() {
                    if !chip.join(format!("pwm{line}")).exists() {
                        make_channel(&chip, line.parse().unwrap());
                    }
                }
                if text == "0\n1\n" {
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        })
    };
    let pwm = PwmSysfs::open(&config(root.path(), true)).unwrap();
    kernel.join().unwrap();
    assert_eq!(std::fs::read_to_string(chip.join("export")).unwrap(), "0\n1\n");
    assert_eq!(std::fs::read_to_string(chip.join("pwm1/polarity")).unwrap(), "inversed\n");
    drop(pwm);
    assert_eq!(std::fs::read_to_string(chip.join("pwm0/enable")).unwrap(), "0\n1\n0\n", "drop disables");
}

#[test]
fn missing_chip_is_a_clear_error() {
    let root = tempfile::tempdir().unwrap();
    let e = PwmSysfs::open(&config(root.path(), false)).err().unwrap();
    let text = e.to_string();
    assert!(matches!(e, OpenError::Sysfs { .. }), "{text}");
    assert!(text.contains("pwmchip0/export") && text.contains("export"), "{text}");
}
