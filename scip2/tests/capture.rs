//! The decoder on the real URG-04LX-UG01 reply to `GD0044072501` (scip2.md §6), and the encoder
//! reproducing it byte for byte.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use scip2::{feed, write_scan_reply, Encoding, Event, LineReader, ReplyAssembler, Request, Status, StepRange};

const CAPTURE: &[u8] = include_bytes!("data/urg04lx-ug01-gd0044072501.bin");

fn decode_capture() -> (u32, Vec<u32>, usize) {
    let mut reader = LineReader::new();
    let mut assembler = ReplyAssembler::new();
    let mut scans = Vec::new();
    let mut dropped = 0;
    feed(&mut reader, &mut assembler, CAPTURE, |event| match event {
        Event::Scan(scan) => {
            assert_eq!(scan.request, Request::Get { encoding: Encoding::Three, range: StepRange { start: 44, end: 725, cluster: 1 } });
            scans.push((scan.timestamp_ms, scan.values.to_vec()));
        }
        Event::Dropped(_) => dropped += 1,
        other => panic!("unexpected event {other:?}"),
    });
    assert_eq!(scans.len(), 1);
    let (t, v) = scans.remove(0);
    (t, v, dropped)
}

#[test]
fn real_capture_decodes() {
    assert_eq!(CAPTURE.len(), 2134);
    let (timestamp, values, dropped) = decode_capture();
    assert_eq!(dropped, 0, "no checksum error in the real capture");
    assert_eq!(values.len(), 682);
    assert_eq!(&values[..4], &[6, 6, 6, 4190]);
    assert_eq!(values.iter().filter(|&&v| v < 20).count(), 85);
    assert_eq!(values.iter().filter(|&&v| v == 0).count(), 53);
    assert_eq!(values.iter().filter(|&&v| v == 6).count(), 24);
    assert_eq!(values.iter().filter(|&&v| v == 7).count(), 8);
    assert_eq!(timestamp, 11_149_560);
    let data_lines: Vec<&[u8]> = CAPTURE.split(|&b| b == b'\n').skip(3).take_while(|l| !l.is_empty()).collect();
    assert_eq!(data_lines.len(), 32);
    assert_eq!(data_lines.iter().filter(|l| l.len() == 65).count(), 31);
    assert_eq!(data_lines[31].len(), 63);
}

#[test]
fn encoder_reproduces_the_capture_byte_for_byte() {
    let (timestamp, values, _) = decode_capture();
    let mut out = Vec::new();
    write_scan_reply(b"GD0044072501", Status::OK, timestamp, &values, Encoding::Three, &mut out);
    assert_eq!(out, CAPTURE);
}

#[test]
fn every_single_byte_corruption_is_detected_or_harmless() {
    // Flip the low bit of each byte in turn: the scan must be dropped or (for a byte the codec
    // does not read, like nothing here) decode to the same values — never wrong values.
    let (_, good, _) = decode_capture();
    for i in 0..CAPTURE.len() {
        if CAPTURE[i] == b'\n' {
            continue;
        }
        let mut bytes = CAPTURE.to_vec();
        bytes[i] ^= 1;
        let mut reader = LineReader::new();
        let mut assembler = ReplyAssembler::new();
        feed(&mut reader, &mut assembler, &bytes, |event| {
            if let Event::Scan(scan) = event {
                assert_eq!(scan.values, &good[..], "corrupt byte {i} gave different values");
            }
        });
    }
}
