//! Request lines (the emulator's parser, also used for echoes), status lines and KEY:value lines.
//! Must never panic; a request that parses must re-encode to a line that parses the same.
#![no_main]

use libfuzzer_sys::fuzz_target;
use scip2::{info, Request, SensorParams, Status, VersionInfo};

fuzz_target!(|data: &[u8]| {
    if let Ok(parsed) = Request::parse(data) {
        let line = parsed.request.to_line();
        let again = Request::parse(&line[..line.len() - 1]).expect("re-encoded request parses");
        assert_eq!(again.request, parsed.request);
    }
    let _ = Status::parse(data);
    let _ = info::parse_kv(data);
    let lines: Vec<Vec<u8>> = data.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    let _ = SensorParams::parse(&lines);
    let _ = VersionInfo::parse(&lines);
});
