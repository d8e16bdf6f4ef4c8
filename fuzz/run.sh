#!/usr/bin/env bash
# Runs every fuzz target for a bounded time (seconds per target, default 60). Needs nightly and
# cargo-fuzz (`cargo install cargo-fuzz`). Seeds: the real capture and a handshake.
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-60}
mkdir -p corpus/reply_stream corpus/request_parse corpus/scan_roundtrip
cp ../scip2/tests/data/urg04lx-ug01-gd0044072501.bin corpus/reply_stream/capture
for target in reply_stream request_parse scan_roundtrip; do
    echo "== $target for ${secs}s"
    cargo +nightly fuzz run -O "$target" "corpus/$target" -- -max_total_time="$secs" -max_len=8192 2>&1 | grep -E "^(#[0-9]+ +DONE|Done|==|INFO: -max_total_time)|panicked|ERROR|SUMMARY" || true
done
