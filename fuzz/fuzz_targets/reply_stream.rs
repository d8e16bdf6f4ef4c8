//! Arbitrary bytes through the line reader and the reply assembler — exactly what the driver's
//! `Session::next_event` runs on every byte from the device. Must never panic, and every scan it
//! emits must carry as many values as its echo asks for.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scip2::{Event, LineReader, ReplyAssembler, Request};

fuzz_target!(|data: &[u8]| {
    let mut reader = LineReader::new();
    let mut assembler = ReplyAssembler::new();
    // Split the input in two feeds, as reads from a port would.
    let cut = data.first().map_or(0, |&b| usize::from(b)).min(data.len());
    for chunk in [&data[..cut], &data[cut..]] {
        for &b in chunk {
            let Some(line) = reader.push(b) else { continue };
            if let Some(Event::Scan(s)) = assembler.push(line) {
                let expected = match s.request {
                    Request::Measure { range, .. } | Request::Get { range, .. } => range.values(),
                    _ => panic!("scan from a non-scan request"),
                };
                assert_eq!(s.values.len(), expected);
                assert!(s.timestamp_ms < 1 << 24);
            }
        }
    }
});
