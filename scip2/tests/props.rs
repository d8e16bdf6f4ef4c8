//! Property tests: encode ∘ decode is the identity, whole scans round-trip through the line reader
//! and assembler, and no byte sequence makes the parser panic.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use proptest::prelude::*;
use scip2::{decode, encode_into, feed, write_scan_reply, Encoding, Event, LineReader, ReplyAssembler, Request, Status, StepRange};

proptest! {
    #[test]
    fn two_char_round_trip(v in 0u32..4096) {
        let mut out = Vec::new();
        encode_into(v, 2, &mut out);
        prop_assert_eq!(out.len(), 2);
        prop_assert_eq!(decode(&out), Ok(v));
    }

    #[test]
    fn three_char_round_trip(v in 0u32..(1 << 18)) {
        let mut out = Vec::new();
        encode_into(v, 3, &mut out);
        prop_assert_eq!(decode(&out), Ok(v));
    }

    #[test]
    fn four_char_round_trip(v in 0u32..(1 << 24)) {
        let mut out = Vec::new();
        encode_into(v, 4, &mut out);
        prop_assert_eq!(decode(&out), Ok(v));
        prop_assert_eq!(scip2::encode::<4>(v).to_vec(), out);
    }

    #[test]
    fn decode_encode_round_trip(chars in proptest::collection::vec(0x30u8..=0x6f, 1..=4)) {
        let v = decode(&chars).unwrap();
        let mut out = Vec::new();
        encode_into(v, chars.len(), &mut out);
        prop_assert_eq!(out, chars);
    }

    #[test]
    fn whole_scans_round_trip(
        start in 0u16..769,
        len in 1u16..769,
        cluster in 0u8..100,
        two in any::<bool>(),
        timestamp in 0u32..(1 << 24),
        remaining in 0u8..100,
        seed in any::<u64>(),
    ) {
        let end = (start + len - 1).min(768);
        let range = StepRange { start, end, cluster };
        let encoding = if two { Encoding::Two } else { Encoding::Three };
        let mut x = seed | 1;
        let values: Vec<u32> = (0..range.values()).map(|_| {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            (x % u64::from(encoding.max_value() + 1)) as u32
        }).collect();
        let request = Request::Measure { encoding, range, skip: 0, scans: remaining };
        let echo = request.to_line();
        let mut bytes = Vec::new();
        write_scan_reply(&echo[..echo.len() - 1], Status::SCAN_DATA, timestamp, &values, encoding, &mut bytes);
        let mut got = Vec::new();
        feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |e| match e {
            Event::Scan(s) => got.push((s.request, s.timestamp_ms, s.values.to_vec())),
            other => panic!("unexpected {other:?}"),
        });
        prop_assert_eq!(got, vec![(request, timestamp, values)]);
    }

    #[test]
    fn parser_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let mut events = 0usize;
        feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |_| events += 1);
        prop_assert!(events <= bytes.len());
    }

    #[test]
    fn parser_resyncs_after_garbage(garbage in proptest::collection::vec(any::<u8>(), 0..512)) {
        // Any garbage, then a newline and a valid scan reply: the scan comes out.
        let values: Vec<u32> = (0..682).map(|i| 20 + i).collect();
        let mut bytes = garbage;
        bytes.extend_from_slice(b"\n\n");
        write_scan_reply(b"MD0044072501000", Status::SCAN_DATA, 42, &values, Encoding::Three, &mut bytes);
        let mut scans = 0;
        feed(&mut LineReader::new(), &mut ReplyAssembler::new(), &bytes, |e| if let Event::Scan(s) = e {
            assert_eq!(s.values, &values[..]);
            scans += 1;
        });
        prop_assert_eq!(scans, 1);
    }

    #[test]
    fn request_parser_never_panics(line in proptest::collection::vec(any::<u8>(), 0..64)) {
        let _ = Request::parse(&line);
        let _ = scip2::info::parse_kv(&line);
        let _ = Status::parse(&line);
    }
}
