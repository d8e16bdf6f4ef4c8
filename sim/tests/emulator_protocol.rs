//! The emulator over a real pty: every command of issue 3 with its replies and error statuses,
//! and the byte-for-byte reproduction of the real UG01 capture.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod emulator_support;

use std::time::Duration;

use emulator_support::{link_path, with_timeout, Client};
use scip2::{feed, Event, LineReader, ReplyAssembler};
use sim::emulator::{Emulator, EmulatorConfig, FixedSource, Model, PatternSource, Responder, STEPS};

const CAPTURE: &[u8] = include_bytes!("../../scip2/tests/data/urg04lx-ug01-gd0044072501.bin");

fn capture_values() -> (u32, Vec<u32>) {
    let mut out = (0, Vec::new());
    feed(&mut LineReader::new(), &mut ReplyAssembler::new(), CAPTURE, |e| {
        if let Event::Scan(s) = e {
            out = (s.timestamp_ms, s.values.to_vec());
        }
    });
    out
}

fn capture_ranges() -> [u16; STEPS] {
    let (_, values) = capture_values();
    let mut ranges = [0u16; STEPS];
    for (i, v) in values.iter().enumerate() {
        ranges[44 + i] = *v as u16;
    }
    ranges
}

#[test]
fn responder_reproduces_the_real_capture_byte_for_byte() {
    let (timestamp, _) = capture_values();
    assert_eq!(timestamp, 11_149_560);
    let mut r = Responder::new(Model::Urg04lxUg01, "H1510998", false);
    let mut out = Vec::new();
    r.handle_line(b"BM", 0, &mut out);
    assert_eq!(out, b"BM\n00P\n\n");
    out.clear();
    r.handle_line(b"GD0044072501", 0, &mut out);
    assert!(out.is_empty(), "GD answers with the next scan");
    assert!(r.wants_scan());
    assert_eq!(r.on_scan(timestamp, &capture_ranges(), &mut out), 1);
    assert_eq!(out, CAPTURE);
}

#[test]
fn gd_over_the_pty_matches_the_capture_except_its_timestamp() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let handle = Emulator::start(EmulatorConfig::new(&link), Box::new(FixedSource::from_ranges(0, &capture_ranges()))).unwrap();
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"GD0044072501\n"), b"GD0044072501\n10Q\n\n", "GD without BM: laser off");
        assert_eq!(c.request(b"BM\n"), b"BM\n00P\n\n");
        assert_eq!(c.request(b"BM\n"), b"BM\n02R\n\n", "laser already on");
        let got = c.request(b"GD0044072501\n");
        assert_eq!(got.len(), CAPTURE.len());
        assert_eq!(&got[..17], &CAPTURE[..17]);
        assert_eq!(&got[23..], &CAPTURE[23..], "data lines identical to the real sensor's");
        assert!(scip2::checksum_ok(&got[17..22]));
        handle.stop().unwrap();
    });
}

#[test]
fn info_commands_and_error_statuses() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let handle = Emulator::start(EmulatorConfig::new(&link), Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        let vv = c.request(b"VV\n");
        assert!(vv.starts_with(b"VV\n00P\nVEND:Hokuyo Automatic Co.,Ltd.;[\nPROD:SOKUIKI Sensor URG-04LX-UG01(Simple-URG);[\n"), "{}", String::from_utf8_lossy(&vv));
        assert!(vv.ends_with(b"SERI:H1510998;V\n\n"));
        let pp = c.request(b"PP\n");
        assert_eq!(
            String::from_utf8(pp).unwrap(),
            "PP\n00P\nMODL:URG-04LX-UG01(Simple-URG)(Hokuyo Automatic Co.,Ltd.);N\nDMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e\n\n"
        );
        let ii = c.request(b"II\n");
        assert!(String::from_utf8_lossy(&ii).contains("LASR:OFF;7\n"), "{}", String::from_utf8_lossy(&ii));
        for (req, want) in [
            (&b"XX\n"[..], &b"XX\n0Ee\n\n"[..]),
            (b"SCIP2.0\n", b"SCIP2.0\n0Ee\n\n"),
            (b"GDx044072501\n", b"GDx044072501\n01Q\n\n"),
            (b"GD0044x72501\n", b"GD0044x72501\n02R\n\n"),
            (b"GD004407250x\n", b"GD004407250x\n03S\n\n"),
            (b"GD0044076901\n", b"GD0044076901\n04T\n\n"),
            (b"GD0400030001\n", b"GD0400030001\n05U\n\n"),
            (b"MD0044072501x00\n", b"MD0044072501x00\n06V\n\n"),
            (b"MD00440725010x0\n", b"MD00440725010x0\n07W\n\n"),
            (b"MD004407\n", b"MD004407\n0Cc\n\n"),
            (b"TM1\n", b"TM1\n04T\n\n"),
            (b"TM2\n", b"TM2\n03S\n\n"),
            (b"TM0\n", b"TM0\n00P\n\n"),
            (b"TM0\n", b"TM0\n02R\n\n"),
            (b"QT\n", b"QT\n0Ee\n\n"),
            (b"TM2\n", b"TM2\n00P\n\n"),
            (b"QT;id.1\n", b"QT;id.1\n00P\n\n"),
            (b"RS\r\n", b"RS\n00P\n\n"),
        ] {
            assert_eq!(String::from_utf8_lossy(&c.request(req)), String::from_utf8_lossy(want));
        }
        c.send(b"TM0\n");
        c.request(b"TM1\n");
        handle.stop().unwrap();
    });
}

#[test]
fn tm1_reads_the_sensor_clock_from_its_start_value() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.clock_start_ms = 16_777_000;
        let handle = Emulator::start(config, Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"TM0\n"), b"TM0\n00P\n\n");
        let tm1 = c.request(b"TM1\n");
        assert_eq!(&tm1[..8], b"TM1\n00P\n");
        let t = scip2::decode(&tm1[8..12]).unwrap();
        assert!(scip2::checksum_ok(&tm1[8..13]));
        // Started 216 ms before the 24-bit wrap: either just before it or wrapped to a small value.
        assert!(!(5000..16_777_000).contains(&t), "{t}");
        handle.stop().unwrap();
    });
}

#[test]
fn md_counts_down_skips_and_ends() {
    with_timeout(30, || {
        let (_dir, link) = link_path("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.scan_period_s = 0.02;
        let handle = Emulator::start(config, Box::new(PatternSource::new())).unwrap();
        let mut c = Client::open(&link);
        c.send(b"MD0044072501103\n");
        let bytes = c.read_until(Duration::from_secs(5), |b| b.windows(15).filter(|w| w.starts_with(b"MD004407250110")).count() >= 4 && b.ends_with(b"\n\n"));
        let mut echoes = Vec::new();
        let mut timestamps = Vec::new();
        feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |e| match e {
            Event::Reply(r) => echoes.push((String::from_utf8_lossy(&r.echo).into_owned(), r.status.unwrap().as_text())),
            Event::Scan(s) => {
                let scip2::Request::Measure { scans, .. } = s.request else { panic!() };
                assert_eq!(s.values.len(), 682);
                assert_eq!(s.values[0], u32::from(PatternSource::range(PatternSource::index_of(s.values[0] as u16), 44)));
                echoes.push((format!("scan remaining {scans}"), "99".into()));
                timestamps.push(s.timestamp_ms);
            }
            other => panic!("{other:?}"),
        });
        assert_eq!(echoes[0], ("MD0044072501103".to_string(), "00".to_string()));
        assert_eq!(&echoes[1..], &[("scan remaining 2".to_string(), "99".to_string()), ("scan remaining 1".into(), "99".into()), ("scan remaining 0".into(), "99".into())]);
        // Skip 1: every other scan period, 2 × 20 ms apart.
        assert!(timestamps.windows(2).all(|w| w[1] - w[0] >= 30), "{timestamps:?}");
        // After the last scan the stream ends (laser off): GD needs BM again.
        assert_eq!(c.request(b"GD0044072501\n"), b"GD0044072501\n10Q\n\n");
        handle.stop().unwrap();
    });
}

#[test]
fn scip11_start_answers_e_until_switched() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let mut config = EmulatorConfig::new(&link);
        config.start_in_scip11 = true;
        config.model = Model::Urg04lx;
        let handle = Emulator::start(config, Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"QT\n"), b"QT\nE\n\n");
        assert_eq!(c.request(b"SCIP2.0\n"), b"SCIP2.0\n0\n\n");
        assert_eq!(c.request(b"QT\n"), b"QT\n00P\n\n");
        assert!(c.request(b"PP\n").starts_with(b"PP\n00P\nMODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N\n"));
        handle.stop().unwrap();
    });
}

#[test]
fn unplug_removes_the_link_and_replug_brings_a_new_pty_back() {
    with_timeout(20, || {
        let (_dir, link) = link_path("lidar");
        let handle = Emulator::start(EmulatorConfig::new(&link), Box::new(FixedSource::uniform(1000))).unwrap();
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"QT\n"), b"QT\n00P\n\n");
        handle.unplug_for(Duration::from_millis(300));
        // The open slave hangs up: reads end (EIO / 0), and the link is gone.
        let rest = c.read_until(Duration::from_secs(2), |_| false);
        assert!(rest.is_empty());
        assert!(std::fs::symlink_metadata(&link).is_err(), "link removed while unplugged");
        let t0 = std::time::Instant::now();
        while std::fs::symlink_metadata(&link).is_err() {
            assert!(t0.elapsed() < Duration::from_secs(5), "never replugged");
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut c = Client::open(&link);
        assert_eq!(c.request(b"QT\n"), b"QT\n00P\n\n");
        let counters = handle.stop().unwrap();
        assert_eq!((counters.unplugs, counters.replugs), (1, 1));
        assert!(std::fs::symlink_metadata(&link).is_err(), "stop removes the link");
    });
}

#[test]
fn ms_with_clusters_sends_the_smallest_valid_value_of_each_group_in_two_chars() {
    let mut r = Responder::new(Model::Urg04lxUg01, "H1510998", false);
    let mut out = Vec::new();
    r.handle_line(b"MS0044005203001", 0, &mut out);
    assert_eq!(out, b"MS0044005203001\n00P\n\n");
    let mut ranges = [0u16; STEPS];
    // Groups of 3 from step 44: [5000, 7(err), 300], [9, 9, 9] (all errors), [4500, 4800, 30].
    ranges[44..53].copy_from_slice(&[5000, 7, 300, 9, 9, 9, 4500, 4800, 30]);
    out.clear();
    assert_eq!(r.on_scan(1234, &ranges, &mut out), 1);
    let mut values = Vec::new();
    feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &out, |e| match e {
        Event::Scan(s) => {
            assert_eq!(s.request, scip2::Request::Measure { encoding: scip2::Encoding::Two, range: scip2::StepRange { start: 44, end: 52, cluster: 3 }, skip: 0, scans: 0 });
            values = s.values.to_vec();
        }
        other => panic!("{other:?}"),
    });
    assert_eq!(values, vec![300, 9, 30]);
    // The one scan requested was sent: the stream ended and the laser is off again.
    assert!(!r.wants_scan());
    // Values above 4095 saturate in the 2-character encoding (GS/MS cannot carry more).
    r.handle_line(b"BM", 0, &mut out);
    r.handle_line(b"GS0044004400", 0, &mut out);
    out.clear();
    r.on_scan(0, &ranges, &mut out);
    assert!(out.starts_with(b"GS0044004400\n00P\n"));
    assert_eq!(scip2::decode(&out[23..25]), Ok(4095));
}
