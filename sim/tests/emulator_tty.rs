//! The emulator behaves like a sensor behind a real tty (issue 16): a client that opens after
//! another died mid-stream sees at most one old scan, a reader that does not read gets the newest
//! scan rather than a backlog, a repeated GD is refused, and SS keeps the bit rate.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod emulator_support;

use std::time::{Duration, Instant};

use emulator_support::{link_path, with_timeout, Client};
use scip2::{feed, Event, LineReader, ReplyAssembler};
use sim::emulator::{Emulator, EmulatorConfig, FixedSource};

/// Sensor timestamps (ms) of the scans in `bytes` before the reply whose echo is `until`.
fn scans_before(bytes: &[u8], until: &[u8]) -> Vec<u32> {
    let mut stamps = Vec::new();
    let mut done = false;
    feed(&mut LineReader::new(), &mut ReplyAssembler::new(), bytes, |e| match e {
        Event::Scan(s) if !done => stamps.push(s.timestamp_ms),
        Event::Reply(r) if r.echo == until => done = true,
        _ => {}
    });
    assert!(done, "no {} reply in {} bytes", String::from_utf8_lossy(until), bytes.len());
    stamps
}

#[test]
fn a_client_opening_after_one_died_mid_stream_sees_at_most_one_old_scan() {
    with_timeout(30, || {
        let (_dir, link) = link_path("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.02;
        let started = Instant::now();
        let handle = Emulator::start(config, Box::new(FixedSource::uniform(1000))).unwrap();
        let mut first = Client::open(&link);
        first.send(b"MD0044072500000\n");
        // Dies in the middle of a scan reply: the ack, one scan and a part of the next.
        let got = first.read_until(Duration::from_secs(5), |b| b.len() > 2 * 2140);
        assert!(got.len() > 2 * 2140, "the stream started");
        drop(first);
        // 50 scans (~107 KB, more than the tty's own buffer) are measured with nobody reading.
        std::thread::sleep(Duration::from_secs(1));
        let opened_ms = started.elapsed().as_millis() as u32;
        let mut second = Client::open(&link);
        second.send(b"QT\n");
        let bytes = second.read_until(Duration::from_secs(5), |b| b.windows(8).any(|w| w == b"QT\n00P\n\n"));
        let stamps = scans_before(&bytes, b"QT");
        // Old = measured before the open (the emulator's clock starts a little after `started`,
        // so a scan stamped 5 ms or more before `opened_ms` surely was).
        let old: Vec<_> = stamps.iter().filter(|&&t| t + 5 < opened_ms).collect();
        println!("opened at {opened_ms} ms; scans before QT: {stamps:?}");
        assert!(old.len() <= 1, "{} old scans after a fresh open: {old:?}", old.len());
        let counters = handle.stop().unwrap();
        assert!(counters.scans_measured >= 40, "the sensor kept scanning: {counters:?}");
        assert!(counters.bytes_discarded > 40 * 2000, "old scans were discarded: {counters:?}");
    });
}

#[test]
fn a_reader_that_does_not_read_gets_the_newest_scan_not_a_backlog() {
    with_timeout(30, || {
        let (_dir, link) = link_path("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.005;
        let started = Instant::now();
        let handle = Emulator::start(config, Box::new(FixedSource::uniform(1000))).unwrap();
        let mut client = Client::open(&link);
        client.send(b"MD0044072500000\n");
        // 400 scans (~850 KB) while the port is held open but not read: far more than the tty
        // (~64 KiB) and the emulator's own queue can hold.
        std::thread::sleep(Duration::from_secs(2));
        let quit_ms = started.elapsed().as_millis() as u32;
        client.send(b"QT\n");
        let bytes = client.read_until(Duration::from_secs(5), |b| b.windows(8).any(|w| w == b"QT\n00P\n\n"));
        let stamps = scans_before(&bytes, b"QT");
        println!("QT at {quit_ms} ms; {} scans before its reply, last at {:?} ms", stamps.len(), stamps.last());
        assert!(stamps.windows(2).all(|w| w[0] < w[1]), "scans in order");
        // What the tty held is the oldest; after it comes the newest, not a scan from a second
        // after the reader stopped (what a queue that drops the newest would give).
        let last = *stamps.last().unwrap();
        assert!(last + 500 > quit_ms, "newest scan before QT is from {last} ms, QT at {quit_ms} ms");
        let counters = handle.stop().unwrap();
        assert!(counters.bytes_discarded > 0, "{counters:?}");
    });
}

#[test]
fn a_second_gd_sent_together_is_refused_and_the_first_answered() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let handle = Emulator::start(EmulatorConfig::new(&link), Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"BM\n"), b"BM\n00P\n\n");
        c.send(b"GD0044072501\nGD0044072501\n");
        // The error reply (18 bytes) and the scan (2134 bytes).
        let bytes = c.read_until(Duration::from_secs(2), |b| b.len() >= 18 + 2134);
        let mut events = Vec::new();
        feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |e| match e {
            Event::Reply(r) => events.push(format!("reply {} {}", String::from_utf8_lossy(&r.echo), r.status.unwrap().as_text())),
            Event::Scan(s) => events.push(format!("scan {}", s.values.len())),
            other => panic!("{other:?}"),
        });
        // The second is answered at once with 0B ("command repeated", scip2.md §1, §3); the
        // first with the next scan.
        assert_eq!(events, ["reply GD0044072501 0B", "scan 682"]);
        assert!(bytes.starts_with(b"GD0044072501\n0Bb\n\n"));
        // Once the first is answered, GD works again.
        assert_eq!(c.request(b"GD0044072501\n").len(), 2134);
        handle.stop().unwrap();
    });
}

#[test]
fn ss_keeps_the_bit_rate_and_ii_reports_it() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let handle = Emulator::start(EmulatorConfig::new(&link), Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        let sbps = |c: &mut Client| {
            let ii = String::from_utf8(c.request(b"II\n")).unwrap();
            ii.lines().find(|l| l.starts_with("SBPS:")).unwrap().to_string()
        };
        assert_eq!(sbps(&mut c), "SBPS:19200[bps]<-Default setting by user;A");
        assert_eq!(c.request(b"SS019200\n"), b"SS019200\n03S\n\n", "already at that rate");
        assert_eq!(c.request(b"SS038400\n"), b"SS038400\n02R\n\n", "38.4 kbps is not supported");
        assert_eq!(c.request(b"SS115200\n"), b"SS115200\n00P\n\n");
        let line = sbps(&mut c);
        assert!(line.starts_with("SBPS:115200[bps];"), "{line}");
        let (text, sum) = line.rsplit_once(';').unwrap();
        assert!(scip2::checksum_ok(format!("{text}{sum}").as_bytes()), "{line}");
        assert_eq!(c.request(b"SS115200\n"), b"SS115200\n03S\n\n");
        // RS puts the bit rate back to its default (scip2.md §3).
        assert_eq!(c.request(b"RS\n"), b"RS\n00P\n\n");
        assert_eq!(c.request(b"SS019200\n"), b"SS019200\n03S\n\n");
        handle.stop().unwrap();
    });
}
