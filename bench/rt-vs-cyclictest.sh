#!/usr/bin/env bash
# Real time under load (issue #17): rt-loop's wake latency side by side with cyclictest's, on a
# quiet machine and under `stress-ng --cpu 2 --io 1 --vm 1 --vm-bytes 256M`, then the thesis
# run (`robot run --json`, configs/fast, as `cargo robot run`) under the same load: within 1 cm / 1°, no
# collision. Prints both p99s and their ratio per condition and the run's figures; exit 1 when
# the run under load misses its tolerances.
#
#   bench/rt-vs-cyclictest.sh [SECONDS]        (default 30 s per side-by-side measurement)
#   SKIP_RUN=1 bench/rt-vs-cyclictest.sh 10    (latency only)
#
# Installs rt-tests (cyclictest) and stress-ng with apt when missing. Both latency programs run
# at SCHED_FIFO 80 with a 1 ms period, as rt-loop's config does; cyclictest is not pinned, rt-loop
# pins itself to `realtime.core`. Uses $CARGO_TARGET_DIR (default ./target) for the release build.
# The load average is printed beside each figure: a shared machine's other work shows in both.
set -euo pipefail

cd "$(dirname "$0")/.."
SECS="${1:-30}"
TARGET="${CARGO_TARGET_DIR:-target}"
WORK="$(mktemp -d /tmp/rt-vs-cyclictest.XXXXXX)"
STRESS_PID=""
cleanup() {
    if [ -n "$STRESS_PID" ]; then kill "$STRESS_PID" 2>/dev/null || true; wait "$STRESS_PID" 2>/dev/null || true; fi
}
trap cleanup EXIT

need() { # need COMMAND PACKAGE
    command -v "$1" >/dev/null 2>&1 && return
    echo "installing $2 (for $1)" >&2
    local sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get install -y "$2" >/dev/null 2>&1 || { $sudo apt-get update >/dev/null && $sudo apt-get install -y "$2" >/dev/null; }
    command -v "$1" >/dev/null 2>&1 || { echo "error: $1 still missing after installing $2" >&2; exit 2; }
}
need cyclictest rt-tests
need stress-ng stress-ng
need jq jq

# The same package set `cargo robot run` builds, so features unify and nothing is rebuilt twice.
echo "building (release) ..." >&2
cargo build --release --quiet -p bringup -p sim -p perception -p rt-loop --bins --examples
RT="$TARGET/release/rt-loop"

# p99 (µs) of a cyclictest histogram file: "<µs> <count>" lines, overflows beyond the last bucket
# counted as above it (so they can only raise the percentile).
hist_p99() {
    awk '
        /^#/ { if ($0 ~ /Histogram Overflows/) { split($0, a, ":"); over += a[2] + 0 } next }
        NF >= 2 { n++; us[n] = $1; c[n] = $2; total += $2 }
        END {
            total += over; want = 0.99 * total; seen = 0
            for (i = 1; i <= n; i++) { seen += c[i]; if (seen >= want) { print us[i] + 0; exit } }
            print "overflow"
        }' "$1"
}

# measure LABEL: rt-loop (null motor) and cyclictest for SECS seconds, side by side.
measure() {
    local label="$1" load
    load="$(cut -d' ' -f1-3 /proc/loadavg)"
    cyclictest -m -p 80 -i 1000 -l "$((SECS * 1000))" -q -h 10000 --histfile="$WORK/ct-$label.hist" >/dev/null &
    local ct=$!
    "$RT" --motor null --duration "$SECS" --timing-summary "$WORK/rt-$label.json" --prefix "bench_rt_$$_$label" >/dev/null 2>"$WORK/rt-$label.log"
    wait "$ct"
    local rt_p99 ct_p99 ratio
    rt_p99="$(jq -r '.wake_p99_us' "$WORK/rt-$label.json")"
    ct_p99="$(hist_p99 "$WORK/ct-$label.hist")"
    ratio="$(awk -v a="$rt_p99" -v b="$ct_p99" 'BEGIN { if (b + 0 > 0) printf "%.2f", a / b; else print "n/a" }')"
    # With `[realtime] wake_spin_us` on, rt-loop's wake is after its spin; its timer's own latency
    # (the sleep's return − its target) is what cyclictest measures, so both are printed.
    local timer_p99 timer_ratio
    timer_p99="$(jq -r '.timer_wake_p99_us' "$WORK/rt-$label.json")"
    timer_ratio="$(awk -v a="$timer_p99" -v b="$ct_p99" 'BEGIN { if (b + 0 > 0) printf "%.2f", a / b; else print "n/a" }')"
    printf '%-6s load %-15s rt-loop wake p99 %8.1f µs (max %8.1f, overruns %s of %s; timer p99 %6.1f µs, past deadline %s)   cyclictest p99 %6s µs   ratio %s (timer %s)\n' \
        "$label" "$load" "$rt_p99" "$(jq -r '.wake_max_us' "$WORK/rt-$label.json")" \
        "$(jq -r '.overruns' "$WORK/rt-$label.json")" "$(jq -r '.cycles' "$WORK/rt-$label.json")" \
        "$timer_p99" "$(jq -r '.timer_past_deadline' "$WORK/rt-$label.json")" "$ct_p99" "$ratio" "$timer_ratio"
}

measure quiet
stress-ng --cpu 2 --io 1 --vm 1 --vm-bytes 256M --timeout 0 >/dev/null 2>&1 &
STRESS_PID=$!
sleep 3
measure load

[ "${SKIP_RUN:-0}" = 1 ] && exit 0
echo "thesis run (configs/fast) under the same load ..." >&2
# `cargo robot run --json`, with the binaries just built (no second cargo under load).
"$TARGET/release/robot" run --json >"$WORK/run.json" 2>"$WORK/run.log" || true
if ! jq -e . "$WORK/run.json" >/dev/null 2>&1; then
    echo "error: robot run printed no JSON summary; its log: $WORK/run.log" >&2
    exit 1
fi
jq -r '"run   outcome \(.outcome), success \(.success), final error \(.final_position_error_m * 1000 | . * 10 | round / 10) mm / \(.final_heading_error_deg * 100 | round / 100)°, collisions \(.collisions), overruns \(.loop_overruns) of \(.loop_cycles), pose fix → applied p50 \(.pose_fix_to_applied_p50_ms) ms p99 \(.pose_fix_to_applied_p99_ms) ms"' "$WORK/run.json"
jq -e '.final_position_error_m <= 0.01 and .final_heading_error_deg <= 1.0 and .collisions == 0' "$WORK/run.json" >/dev/null \
    || { echo "FAILED: the run under load missed 1 cm / 1° or collided ($WORK/run.json)" >&2; exit 1; }
echo "ok: within 1 cm / 1°, no collision under load (files in $WORK)"
