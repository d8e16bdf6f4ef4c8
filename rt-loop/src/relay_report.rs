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

/// What the backup relay did for one input kind: inputs it took, took first, and took in time
/// where the main relay's copy missed that cycle or never came (the late ones it saved).
#[derive(Debug, Default, PartialEq, Eq)]
struct BackupDid {
    took: usize,
    first: usize,
    saved: usize,
}

/// With a backup relay (`relay_backup.rs`) an input is recorded once per relay that took it;
/// the cycle used the first push (`relay_merge.rs`), so that one is judged. Returns the firsts,
/// and per input kind what the backup did.
fn firsts(mut judged: Vec<Judged>) -> (Vec<Judged>, [BackupDid; 3]) {
    judged.sort_by_key(|j| (j.rec.input as u8, j.rec.seq, j.rec.publish, j.rec.pushed));
    let mut out: Vec<Judged> = Vec::with_capacity(judged.len());
    let mut did: [BackupDid; 3] = Default::default();
    let mut i = 0;
    while i < judged.len() {
        let same = |j: &Judged| (j.rec.input, j.rec.seq, j.rec.publish) == (judged[i].rec.input, judged[i].rec.seq, judged[i].rec.publish);
        let n = judged[i..].iter().take_while(|j| same(j)).count();
        let group = &judged[i..i + n];
        let d = &mut did[group[0].rec.input as usize];
        if let Some(b) = group.iter().find(|j| j.rec.via == Via::Backup) {
            d.took += 1;
            let first_is_backup = group[0].rec.via == Via::Backup;
            d.first += usize::from(first_is_backup);
            let main_missed = group.iter().find(|j| j.rec.via != Via::Backup).is_none_or(|m| m.missed);
            d.saved += usize::from(first_is_backup && !b.missed && main_missed);
        }
        out.push(Judged { rec: group[0].rec, cycle: group[0].cycle, missed: group[0].missed });
        i += n;
    }
    (out, did)
}

/// The report, one paragraph per input kind. `cycles` in any order.
pub fn report(records: &[TraceRecord], cycles: &[CycleTimes]) -> String {
    let mut cycles = cycles.to_vec();
    cycles.sort_by_key(|c| c.wake);
    let mut out = String::new();
    let wake: Vec<f64> = cycles.iter().map(|c| us(c.wake, c.deadline)).collect();
    let compute: Vec<f64> = cycles.iter().map(|c| us(c.compute_end, c.wake)).collect();
    let _ = writeln!(out, "cycles {}: wake − deadline {}; wake → compute end {}", cycles.len(), spread(&wake), spread(&compute));
    let (judged, backup) = firsts(judge(records, &cycles));
    for (input, name) in [(TracedInput::PoseFix, "pose fix"), (TracedInput::Safety, "safety"), (TracedInput::Command, "command")] {
        let all: Vec<&Judged> = judged.iter().filter(|j| j.rec.input == input).collect();
        let missed: Vec<&Judged> = all.iter().copied().filter(|j| j.missed).collect();
        let via = |set: &[&Judged], v: Via| set.iter().filter(|j| j.rec.via == v).count();
        let _ = writeln!(
            out,
            "{name}: {} traced, {} pushed after their cycle woke ({:.1} %); taken first by tick/wake/scan poll/backup relay: all {}/{}/{}/{}, missed {}/{}/{}/{}",
            all.len(),
            missed.len(),
            100.0 * missed.len() as f64 / all.len().max(1) as f64,
            via(&all, Via::Tick),
            via(&all, Via::Wake),
            via(&all, Via::Scan),
            via(&all, Via::Backup),
            via(&missed, Via::Tick),
            via(&missed, Via::Wake),
            via(&missed, Via::Scan),
            via(&missed, Via::Backup)
        );
        let b = &backup[input as usize];
        if b.took > 0 {
            let _ = writeln!(out, "  backup relay: took {}, first {}; in time where the main relay's copy missed its cycle or never came: {}", b.took, b.first, b.saved);
        }
        if all.is_empty() {
            continue;
        }
        let woken: Vec<&Judged> = all.iter().copied().filter(|j| matches!(j.rec.via, Via::Wake | Via::Backup)).collect();
        let resp: Vec<f64> = woken.iter().map(|j| us(j.rec.pass_start, j.rec.publish)).collect();
        let work: Vec<f64> = woken.iter().map(|j| us(j.rec.pushed, j.rec.pass_start)).collect();
        let _ = writeln!(out, "  taken first on a wake, either relay ({}): publish → pass began {}; pass began → pushed {}", woken.len(), spread(&resp), spread(&work));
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

    #[test]
    fn with_a_backup_relay_the_first_push_of_an_input_is_judged_and_its_saves_counted() {
        let ms = 1_000_000;
        let cycles: Vec<CycleTimes> = (1..5u64)
            .map(|k| CycleTimes { deadline: Stamp::from_nanos(k * ms), wake: Stamp::from_nanos(k * ms + 10_000), compute_end: Stamp::from_nanos(k * ms + 30_000) })
            .collect();
        let rec = |seq: u64, publish: u64, pushed: u64, via: Via| TraceRecord { seq, publish: Stamp::from_nanos(publish), pass_start: Stamp::from_nanos(publish), pushed: Stamp::from_nanos(pushed), via, ..Default::default() };
        let text = report(
            &[
                // Fix 1: the main relay's scan poll pushed it after the 2.01 ms wake, the backup before.
                rec(1, 1_900_000, 2_150_000, Via::Scan),
                rec(1, 1_900_000, 1_950_000, Via::Backup),
                // Fix 2: the main relay first and in time, the backup's copy later.
                rec(2, 2_500_000, 2_510_000, Via::Scan),
                rec(2, 2_500_000, 2_560_000, Via::Backup),
                // Fix 3: only the main relay, late.
                rec(3, 3_000_000, 3_020_000, Via::Wake),
            ],
            &cycles,
        );
        assert!(text.contains("pose fix: 3 traced, 1 pushed after their cycle woke"), "{text}");
        assert!(text.contains("taken first by tick/wake/scan poll/backup relay: all 0/1/1/1, missed 0/1/0/0"), "{text}");
        assert!(text.contains("backup relay: took 2, first 1; in time where the main relay's copy missed its cycle or never came: 1"), "{text}");
    }
}
