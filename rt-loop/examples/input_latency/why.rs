//! Why an input missed the first cycle after its publish (issue #17, step 1): the relay's trace
//! of each input joined with the cycles' own timing records (`robot/timing`).

use rt_loop::relay_trace::{TraceRecord, TracedInput, Via};
use shared_types::channels::CycleRecord;
use shared_types::stats::percentile;

/// One input the cycle should have used: the first cycle that woke after its publish.
struct Judged {
    rec: TraceRecord,
    /// That cycle's deadline − the publish (µs; negative: published after the deadline, before
    /// the wake).
    before_deadline_us: f64,
    /// Pushed into the ring after that cycle woke (it waited for the next one).
    missed: bool,
}

fn judge(records: &[TraceRecord], cycles: &[CycleRecord]) -> Vec<Judged> {
    records
        .iter()
        .filter_map(|r| {
            let i = cycles.partition_point(|c| c.wake <= r.publish);
            let c = cycles.get(i)?;
            let before_deadline_us = (c.deadline.nanos as f64 - r.publish.nanos as f64) / 1000.0;
            Some(Judged { rec: *r, before_deadline_us, missed: r.pushed > c.wake })
        })
        .collect()
}

fn us(a: shared_types::Stamp, b: shared_types::Stamp) -> f64 {
    (a.nanos as f64 - b.nanos as f64) / 1000.0
}

fn p(values: &[f64], q: f64) -> f64 {
    percentile(values, q).unwrap_or(f64::NAN)
}

/// Prints, per input kind, how many missed their cycle and, for those, where the relay was.
pub fn report(records: &[TraceRecord], cycles: &mut [CycleRecord]) {
    cycles.sort_by_key(|c| c.wake);
    let judged = judge(records, cycles);
    for (input, name) in [(TracedInput::PoseFix, "pose fix"), (TracedInput::Safety, "safety"), (TracedInput::Command, "command")] {
        let all: Vec<&Judged> = judged.iter().filter(|j| j.rec.input == input).collect();
        let missed: Vec<&Judged> = all.iter().copied().filter(|j| j.missed).collect();
        let via = |set: &[&Judged], v: Via| set.iter().filter(|j| j.rec.via == v).count();
        println!(
            "why {name}: {} traced, {} pushed after their cycle woke; taken by tick/wake/poll: all {}/{}/{}, missed {}/{}/{}",
            all.len(),
            missed.len(),
            via(&all, Via::Tick),
            via(&all, Via::Wake),
            via(&all, Via::Poll),
            via(&missed, Via::Tick),
            via(&missed, Via::Wake),
            via(&missed, Via::Poll)
        );
        let resp: Vec<f64> = all.iter().map(|j| us(j.rec.pass_start, j.rec.publish)).collect();
        let push: Vec<f64> = all.iter().map(|j| us(j.rec.pushed, j.rec.publish)).collect();
        println!("    all: publish → relay pass began p50 {:.0} p99 {:.0} µs; publish → pushed p50 {:.0} p99 {:.0} max {:.0} µs", p(&resp, 0.5), p(&resp, 0.99), p(&push, 0.5), p(&push, 0.99), p(&push, 1.0));
        if missed.is_empty() {
            continue;
        }
        let before: Vec<f64> = missed.iter().map(|j| j.before_deadline_us).collect();
        let resp: Vec<f64> = missed.iter().map(|j| us(j.rec.pass_start, j.rec.publish)).collect();
        let work: Vec<f64> = missed.iter().map(|j| us(j.rec.pushed, j.rec.pass_start)).collect();
        println!(
            "    missed: published before the deadline p0 {:.0} p50 {:.0} p100 {:.0} µs; publish → pass began p50 {:.0} max {:.0} µs; pass began → pushed p50 {:.0} max {:.0} µs",
            p(&before, 0.0),
            p(&before, 0.5),
            p(&before, 1.0),
            p(&resp, 0.5),
            p(&resp, 1.0),
            p(&work, 0.5),
            p(&work, 1.0)
        );
        let mut buckets = [0usize; 6];
        for b in &before {
            // < 0, 0–50, 50–100, 100–200, 200–500, ≥ 500 µs before the deadline
            let k = [0.0, 50.0, 100.0, 200.0, 500.0].iter().filter(|edge| b >= edge).count();
            buckets[k] += 1;
        }
        println!("    missed by publish before the deadline (<0 | 0-50 | 50-100 | 100-200 | 200-500 | ≥500 µs): {buckets:?}");
    }
}
