//! Benchmark: decoding one 682-beam MD reply (line reader + assembler + checksums + values).
//! `cargo run --release -p scip2 --example bench_decode` prints median and p99 in µs.

use std::time::Instant;

use scip2::{write_scan_reply, Encoding, Event, LineReader, ReplyAssembler, Status};

fn main() {
    let capture = include_bytes!("../tests/data/urg04lx-ug01-gd0044072501.bin");
    // The real capture's values as an MD scan reply (same data lines, MD echo, status 99).
    let mut values = Vec::new();
    scip2::feed(&mut LineReader::new(), &mut ReplyAssembler::new(), capture, |e| {
        if let Event::Scan(s) = e {
            values = s.values.to_vec();
        }
    });
    let mut reply = Vec::new();
    write_scan_reply(b"MD0044072501000", Status::SCAN_DATA, 11_149_560, &values, Encoding::Three, &mut reply);

    let mut reader = LineReader::new();
    let mut assembler = ReplyAssembler::new();
    let mut samples = Vec::with_capacity(20_000);
    let mut checksum = 0u64;
    for i in 0..21_000 {
        let t0 = Instant::now();
        let mut beams = 0;
        for &b in &reply {
            if let Some(line) = reader.push(b) {
                if let Some(Event::Scan(s)) = assembler.push(line) {
                    beams = s.values.len();
                    checksum = checksum.wrapping_add(u64::from(s.values[3]));
                }
            }
        }
        let dt = t0.elapsed();
        assert_eq!(beams, 682);
        if i >= 1000 {
            samples.push(dt.as_secs_f64() * 1e6);
        }
    }
    let samples = shared_types::stats::sorted(&samples);
    let pct = |q: f64| shared_types::stats::percentile_of_sorted(&samples, q).unwrap_or(f64::NAN);
    println!(
        "{{\"bench\":\"scip2_decode_md_682\",\"bytes\":{},\"samples\":{},\"median_us\":{:.2},\"p99_us\":{:.2},\"max_us\":{:.2},\"check\":{}}}",
        reply.len(),
        samples.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        checksum % 7
    );
}
