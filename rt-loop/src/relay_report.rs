//! Why an input missed the first cycle after its publish (issue #17): the relay's trace of each
//! input ([`crate::relay_trace`]) joined with the cycles' wakes. Used by the
//! `RT_LOOP_RELAY_TRACE` dump of a real run and by `rt-loop/examples/input_latency/`.
//!
//! An input counts as missed when the relay pushed it into the cycle's ring after the first
//! cycle that woke after its publish had woken (that cycle reads its rings right after its wake,
//! so it used it one cycle later: the run summary's "late"). For each missed one: how long before
//! that wake it was published (the slack it had), how long the relay took to start its pass
//! (perception's send and notify, the kernel's wake of the relay) and to push it, and whether the
//! relay's pass began before the cycle woke (its work was too slow, or the cycle preempted it:
//! both run on one core), or only after the cycle had finished (it waited behind the cycle).

use std::fmt::Write as _;

use shared_types::stats::percentile;
use shared_types::Stamp;

use crate::relay_trace::{CycleTimes, TraceRecord, TracedInput, Via};

/// One input judged against the first cycle that woke after its publish.
struct Judged {
    rec: TraceRecord,
    cycle: CycleTimes,
    /// Pushed into the ring after that cycle woke (it waited for the next one).
    missed: bool,
}

fn us(a: Stamp, b: Stamp) -> f64 {
    (a.nanos as f64 - b.nanos as f64) / 1000.0
}

fn p(values: &[f64], q: f64) -> f64 {
    percentile(values, q).unwrap_or(f64::NAN)
}

/// p50 / p99 / max of `values` in words.
fn spread(values: &[f64]) -> String {
    format!("p50 {:.1} p99 {:.1} max {:.1} µs", p(values, 0.5), p(values, 0.99), p(values, 1.0))
}

fn judge(records: &[TraceRecord], cycles: &[CycleTimes]) -> Vec<Judged> {
    records
        .iter()
        .filter_map(|r| {
            let i = cycles.partition_point(|c| c.wake <= r.publish);
            let cycle = *cycles.get(i)?;
            Some(Judged { rec: *r, cycle, missed: r.pushed > cycle.wake })
        })
        .collect()
}

/// The report, one paragraph per input kind. `cycles` in any order.
pub fn report(records: &[TraceRecord], cycles: &[CycleTimes]) -> String {
    let mut cycles = cycles.to_vec();
    cycles.sort_by_key(|c| c.wake);
    let mut out = String::new();
    let wake: Vec<f64> = cycles.iter().map(|c| us(c.wake, c.deadline)).collect();
    let compute: Vec<f64> = cycles.iter().map(|c| us(c.compute_end, c.wake)).collect();
    let _ = writeln!(out, "cycles {}: wake − deadline {}; wake → compute end {}", cycles.len(), spread(&wake), spread(&compute));
    let judged = judge(records, &cycles);
    for (input, name) in [(TracedInput::PoseFix, "pose fix"), (TracedInput::Safety, "safety"), (TracedInput::Command, "command")] {
        let all: Vec<&Judged> = judged.iter().filter(|j| j.rec.input == input).collect();
        let missed: Vec<&Judged> = all.iter().copied().filter(|j| j.missed).collect();
        let via = |set: &[&Judged], v: Via| set.iter().filter(|j| j.rec.via == v).count();
        let _ = writeln!(
            out,
            "{name}: {} traced, {} pushed after their cycle woke ({:.1} %); taken by tick/wake/scan poll: all {}/{}/{}, missed {}/{}/{}",
            all.len(),
            missed.len(),
            100.0 * missed.len() as f64 / all.len().max(1) as f64,
            via(&all, Via::Tick),
            via(&all, Via::Wake),
            via(&all, Via::Scan),
            via(&missed, Via::Tick),
            via(&missed, Via::Wake),
            via(&missed, Via::Scan)
        );
        if all.is_empty() {
            continue;
        }
        let woken: Vec<&Judged> = all.iter().copied().filter(|j| j.rec.via == Via::Wake).collect();
        let resp: Vec<f64> = woken.iter().map(|j| us(j.rec.pass_start, j.rec.publish)).collect();
        let work: Vec<f64> = woken.iter().map(|j| us(j.rec.pushed, j.rec.pass_start)).collect();
        let _ = writeln!(out, "  taken on a wake ({}): publish → pass began {}; pass began → pushed {}", woken.len(), spread(&resp), spread(&work));
        // δ of the scan poll: publish → in the ring, while the relay was polling for it.
        let polled: Vec<f64> = all.iter().filter(|j| j.rec.via == Via::Scan).map(|j| us(j.rec.pushed, j.rec.publish)).collect();
        if !polled.is_empty() {
            let _ = writeln!(out, "  taken by a scan poll ({}): publish → pushed {}", polled.len(), spread(&polled));
        }
        // Over one period from publish to the wake of the cycle that used it, though not missed:
        // that cycle woke late against the one before (the wake jitter).
        let over: usize = all.iter().filter(|j| !j.missed && us(j.cycle.wake, j.rec.publish) > 1000.0).count();
        let _ = writeln!(out, "  used by the first cycle but > 1 ms after publish (that cycle's wake jitter): {over}");
        if missed.is_empty() {
            continue;
        }
        let slack: Vec<f64> = missed.iter().map(|j| us(j.cycle.wake, j.rec.publish)).collect();
        let resp: Vec<f64> = missed.iter().map(|j| us(j.rec.pass_start, j.rec.publish)).collect();
        let work: Vec<f64> = missed.iter().map(|j| us(j.rec.pushed, j.rec.pass_start)).collect();
        let _ = writeln!(out, "  missed: published before that cycle's wake {}", spread(&slack));
        let _ = writeln!(out, "  missed: publish → pass began {}; pass began → pushed {}", spread(&resp), spread(&work));
        let began_before = missed.iter().filter(|j| j.rec.pass_start < j.cycle.wake).count();
        let behind = missed.iter().filter(|j| j.rec.pass_start >= j.cycle.compute_end).count();
        let _ = writeln!(
            out,
            "  missed: pass began before the cycle woke {began_before} (the relay's work or the cycle's preemption of it); began after the cycle's compute end {behind} (woke behind the cycle); between {}",
            missed.len() - began_before - behind
        );
        // Pushed only after the cycle had run: the input reached the relay after the cycle (its
        // publisher, on the cycle's core, was preempted by the cycle's wake between its stamp and
        // its send); no relay pass could have taken it sooner.
        let after: Vec<f64> = missed.iter().filter(|j| j.rec.pushed >= j.cycle.compute_end).map(|j| us(j.rec.pushed, j.cycle.compute_end)).collect();
        let to_deadline: Vec<f64> = missed.iter().map(|j| us(j.rec.publish, j.cycle.deadline)).collect();
        let _ = writeln!(out, "  missed: pushed after the cycle's compute end {} (by {}); publish − that cycle's deadline {}", after.len(), spread(&after), spread(&to_deadline));
        let mut buckets = [0usize; 6];
        for b in &slack {
            let k = [10.0, 20.0, 30.0, 50.0, 100.0].iter().filter(|edge| b >= edge).count();
            buckets[k] += 1;
        }
        let _ = writeln!(out, "  missed by publish before the wake (<10 | 10-20 | 20-30 | 30-50 | 50-100 | ≥100 µs): {buckets:?}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_pushed_after_its_cycle_woke_counts_as_missed() {
        let ms = 1_000_000;
        let cycles: Vec<CycleTimes> = (1..5u64)
            .map(|k| CycleTimes { deadline: Stamp::from_nanos(k * ms), wake: Stamp::from_nanos(k * ms + 10_000), compute_end: Stamp::from_nanos(k * ms + 30_000) })
            .collect();
        let rec = |publish: u64, pushed: u64| TraceRecord { publish: Stamp::from_nanos(publish), pass_start: Stamp::from_nanos(publish + 2_000), pushed: Stamp::from_nanos(pushed), via: Via::Wake, ..Default::default() };
        // Published 1.5 ms, pushed 1.6 ms: in time for the wake at 2.01 ms. Published 2.005 ms,
        // pushed 2.04 ms: after the wake at 2.01 ms, missed, began before that wake.
        let text = report(&[rec(1_500_000, 1_600_000), rec(2_005_000, 2_040_000)], &cycles);
        assert!(text.contains("pose fix: 2 traced, 1 pushed after their cycle woke"), "{text}");
        assert!(text.contains("pass began before the cycle woke 1"), "{text}");
    }
}
