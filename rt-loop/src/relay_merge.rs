//! One stream out of two relays' rings (issue #17, `[realtime] backup_relay_core`): the main
//! relay and the backup relay (`relay_backup.rs`) both take every pose fix and safety verdict
//! into rings of their own, and the cycle must use each one once, in publish order, from
//! whichever relay pushed it first. Applying a fix twice is not harmless: a P-correction fed in
//! twice moves the model twice as far (a reset fix twice would be), and an older verdict after a
//! newer one would undo its too-close.
//!
//! The order is the input's publish stamp (`CLOCK_MONOTONIC`, the same clock in every process,
//! taken just before the send), then its seq: an input is used when it comes after the last one
//! used, so the other relay's copy of it, and an input older than one already used (a relay that
//! missed one the other did not, e.g. its subscriber buffer overflowed while it was not
//! scheduled), are dropped and counted. A newer fix supersedes an older one in the dual loop
//! anyway. Seq alone would not do: a restarted perception counts from 1 again.

use crate::spsc::Consumer;

/// Which relay's ring an input was used from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The main relay (`relay.rs`).
    Main,
    /// The backup relay (`relay_backup.rs`).
    Backup,
}

/// An input's place in the stream: publish stamp (ns), then seq.
pub type Key = (u64, u64);

/// The merge of one input kind; counts what it did (logged when rt-loop stops).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Merge {
    /// The last input used.
    last: Key,
    /// Used from the main relay's ring / the backup's.
    pub used: [u64; 2],
    /// Dropped: the other relay's copy of an input already used, or older than one used.
    pub dropped: u64,
}

impl Merge {
    /// Pops everything in `main` and `backup`, oldest key first, and calls `apply` on each input
    /// that comes after the last one used. No allocation, no lock: two ring heads compared per
    /// input (real-time safe).
    pub fn drain<T: Copy + Send>(&mut self, main: &mut Consumer<T>, backup: &mut Consumer<T>, key: impl Fn(&T) -> Key, mut apply: impl FnMut(&T, Source)) {
        loop {
            let from = match (main.peek(), backup.peek()) {
                (None, None) => return,
                (Some(_), None) => Source::Main,
                (None, Some(_)) => Source::Backup,
                // The same input in both: the main ring's is taken, the backup's then dropped.
                (Some(a), Some(b)) if key(&a) <= key(&b) => Source::Main,
                _ => Source::Backup,
            };
            let ring = if from == Source::Main { &mut *main } else { &mut *backup };
            let Some(value) = ring.pop() else { return };
            let k = key(&value);
            if k > self.last {
                self.last = k;
                self.used[from as usize] += 1;
                apply(&value, from);
            } else {
                self.dropped += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spsc::ring;

    /// (publish stamp, seq) as the value itself.
    fn key(v: &(u64, u64)) -> Key {
        *v
    }

    fn run(merge: &mut Merge, main: &mut Consumer<(u64, u64)>, backup: &mut Consumer<(u64, u64)>) -> Vec<((u64, u64), Source)> {
        let mut out = Vec::new();
        merge.drain(main, backup, key, |v, s| out.push((*v, s)));
        out
    }

    #[test]
    fn the_same_input_from_both_relays_is_used_once_in_order() {
        let (mut main_tx, mut main) = ring(8, (0, 0));
        let (mut backup_tx, mut backup) = ring(8, (0, 0));
        let mut m = Merge::default();
        // Both relays took 1 and 2; the backup also already took 3.
        for v in [(10, 1), (20, 2)] {
            main_tx.push(v);
            backup_tx.push(v);
        }
        backup_tx.push((30, 3));
        let used = run(&mut m, &mut main, &mut backup);
        assert_eq!(used, vec![((10, 1), Source::Main), ((20, 2), Source::Main), ((30, 3), Source::Backup)]);
        assert_eq!((m.used, m.dropped), ([2, 1], 2));
        // The main relay's copy of 3 comes a cycle later: dropped, not used again.
        main_tx.push((30, 3));
        assert!(run(&mut m, &mut main, &mut backup).is_empty());
        assert_eq!(m.dropped, 3);
        // The next one, first from the main relay, then the backup's copy.
        main_tx.push((40, 4));
        assert_eq!(run(&mut m, &mut main, &mut backup), vec![((40, 4), Source::Main)]);
        backup_tx.push((30, 3));
        backup_tx.push((40, 4));
        assert!(run(&mut m, &mut main, &mut backup).is_empty());
        assert_eq!((m.used, m.dropped), ([3, 1], 5));
    }

    #[test]
    fn out_of_order_heads_are_merged_and_an_older_input_after_a_newer_is_dropped() {
        let (mut main_tx, mut main) = ring(8, (0, 0));
        let (mut backup_tx, mut backup) = ring(8, (0, 0));
        let mut m = Merge::default();
        // The main relay has 2 and 4, the backup 1 and 3 (each missed the other's): all four,
        // in publish order.
        main_tx.push((20, 2));
        main_tx.push((40, 4));
        backup_tx.push((10, 1));
        backup_tx.push((30, 3));
        let used: Vec<u64> = run(&mut m, &mut main, &mut backup).iter().map(|(v, _)| v.1).collect();
        assert_eq!(used, vec![1, 2, 3, 4]);
        // 5 is used from the backup; then the main relay delivers 4½ (published before 5, taken
        // late): it is older than what the cycle already used, dropped.
        backup_tx.push((50, 5));
        run(&mut m, &mut main, &mut backup);
        main_tx.push((45, 9));
        assert!(run(&mut m, &mut main, &mut backup).is_empty());
        assert_eq!(m.dropped, 1);
        // A restarted publisher counts from seq 1 again, with later stamps: used.
        main_tx.push((60, 1));
        assert_eq!(run(&mut m, &mut main, &mut backup), vec![((60, 1), Source::Main)]);
        // Equal stamps (a clock that did not move): seq orders them.
        backup_tx.push((60, 2));
        main_tx.push((60, 2));
        assert_eq!(run(&mut m, &mut main, &mut backup), vec![((60, 2), Source::Main)]);
    }
}
