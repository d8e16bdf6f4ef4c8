//! Arbitrary values and parameters: encode a whole scan reply, decode it, get the same values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scip2::{feed, write_scan_reply, Encoding, Event, LineReader, ReplyAssembler, Request, Status, StepRange};

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let two = data[0] & 1 == 1;
    let encoding = if two { Encoding::Two } else { Encoding::Three };
    let start = u16::from_le_bytes([data[1], data[2]]) % 769;
    let cluster = data[3] % 100;
    let timestamp = u32::from(data[4]) << 16 | u32::from(data[5]) << 8;
    let payload = &data[6..];
    let count = (payload.len() / 2).clamp(1, 769);
    let range = StepRange { start, end: start.saturating_add((count * usize::from(cluster.max(1))) as u16 - 1).min(768), cluster };
    let values: Vec<u32> = (0..range.values())
        .map(|i| {
            let b = [payload.get(2 * i).copied().unwrap_or(0), payload.get(2 * i + 1).copied().unwrap_or(0)];
            u32::from(u16::from_le_bytes(b)) % (encoding.max_value() + 1)
        })
        .collect();
    let request = Request::Measure { encoding, range, skip: 0, scans: 0 };
    let line = request.to_line();
    let mut bytes = Vec::new();
    write_scan_reply(&line[..line.len() - 1], Status::SCAN_DATA, timestamp, &values, encoding, &mut bytes);
    let mut got = None;
    feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |e| match e {
        Event::Scan(s) => got = Some((s.timestamp_ms, s.values.to_vec())),
        other => panic!("{other:?}"),
    });
    assert_eq!(got, Some((timestamp, values)));
});
