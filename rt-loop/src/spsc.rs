//! A fixed-capacity single-producer single-consumer ring of `Copy` values: how the cycle and the
//! relay thread hand messages to each other without allocating or locking. (iceoryx2 0.10
//! allocates an `Rc` for every loaned sample and opens files when a peer connects, so it does
//! not run on the real-time thread; see README.)

use core::cell::UnsafeCell;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;

struct Ring<T> {
    /// Always initialised (filled at creation), so a slot can be filled in place.
    slots: Box<[UnsafeCell<T>]>,
    /// Next slot to write (only the producer stores it).
    head: AtomicUsize,
    /// Next slot to read (only the consumer stores it).
    tail: AtomicUsize,
    dropped: AtomicU64,
}

// SAFETY: a slot is written only by the one producer before `head` publishes it (Release), and
// read only by the one consumer after it saw `head` (Acquire) and before it frees it via `tail`.
unsafe impl<T: Copy + Send> Sync for Ring<T> {}

/// The writing end: the real-time cycle on the outbound rings (odometry, status, timing,
/// duties), the relay thread on the inbound ones (commands, plans, pose fixes, safety, encoders).
pub struct Producer<T>(Arc<Ring<T>>);
/// The reading end: the relay thread on the outbound rings, the cycle on the inbound ones.
pub struct Consumer<T>(Arc<Ring<T>>);

/// A ring of `capacity` slots, each set to `fill`, allocated and touched here (configure time).
pub fn ring<T: Copy + Send>(capacity: usize, fill: T) -> (Producer<T>, Consumer<T>) {
    let slots = (0..capacity.max(1)).map(|_| UnsafeCell::new(fill)).collect();
    let ring = Arc::new(Ring { slots, head: AtomicUsize::new(0), tail: AtomicUsize::new(0), dropped: AtomicU64::new(0) });
    (Producer(ring.clone()), Consumer(ring))
}

impl<T: Copy + Send> Producer<T> {
    /// Appends `value`; when the ring is full the value is dropped and counted (the reader fell
    /// behind; neither side ever waits). Real-time safe: two atomics and a copy.
    pub fn push(&mut self, value: T) -> bool {
        let r = &self.0;
        let head = r.head.load(Ordering::Relaxed);
        let tail = r.tail.load(Ordering::Acquire);
        if head.wrapping_sub(tail) >= r.slots.len() {
            r.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        // SAFETY: the slot is free (head − tail < capacity) and only this producer writes it.
        unsafe { *r.slots[head % r.slots.len()].get() = value };
        r.head.store(head.wrapping_add(1), Ordering::Release);
        true
    }

    /// The next free slot, to fill in place over several cycles (a 6.4 kB timing batch is not
    /// copied at once); `None` when the ring is full. Nothing is sent until [`Producer::commit`].
    pub fn slot(&mut self) -> Option<&mut T> {
        let r = &self.0;
        let head = r.head.load(Ordering::Relaxed);
        if head.wrapping_sub(r.tail.load(Ordering::Acquire)) >= r.slots.len() {
            return None;
        }
        // SAFETY: the slot is free and only this producer touches it until `commit`; the borrow
        // of `self` keeps a second `slot`/`push` from aliasing it.
        Some(unsafe { &mut *r.slots[head % r.slots.len()].get() })
    }

    /// Sends the slot filled through [`Producer::slot`] (no-op when the ring is full).
    pub fn commit(&mut self) {
        let r = &self.0;
        let head = r.head.load(Ordering::Relaxed);
        if head.wrapping_sub(r.tail.load(Ordering::Acquire)) < r.slots.len() {
            r.head.store(head.wrapping_add(1), Ordering::Release);
        }
    }

    /// True when a push would be dropped.
    pub fn is_full(&self) -> bool {
        let r = &self.0;
        r.head.load(Ordering::Relaxed).wrapping_sub(r.tail.load(Ordering::Acquire)) >= r.slots.len()
    }

    /// Values dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.0.dropped.load(Ordering::Relaxed)
    }
}

impl<T: Copy + Send> Consumer<T> {
    /// Calls `f` on the oldest value in place (no copy out: paths are 120 kB) and frees its
    /// slot; `None` when empty. Real-time safe.
    pub fn pop_with<R>(&mut self, f: impl FnOnce(&T) -> R) -> Option<R> {
        let r = &self.0;
        let tail = r.tail.load(Ordering::Relaxed);
        let head = r.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        // SAFETY: as in `pop`; the reference does not outlive this call.
        let result = f(unsafe { &*r.slots[tail % r.slots.len()].get() });
        r.tail.store(tail.wrapping_add(1), Ordering::Release);
        Some(result)
    }

    /// A copy of the oldest value, left in the ring (the merge of two relays' rings looks at
    /// both heads before it takes one, `relay_merge.rs`). Real-time safe.
    pub fn peek(&self) -> Option<T> {
        let r = &self.0;
        let tail = r.tail.load(Ordering::Relaxed);
        let head = r.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        // SAFETY: as in `pop`; the slot stays ours (tail does not move) while it is copied.
        Some(unsafe { *r.slots[tail % r.slots.len()].get() })
    }

    /// The oldest value, if any.
    pub fn pop(&mut self) -> Option<T> {
        let r = &self.0;
        let tail = r.tail.load(Ordering::Relaxed);
        let head = r.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        // SAFETY: the producer published this slot (Acquire on head) and will not touch it until
        // `tail` moves past it below.
        let value = unsafe { *r.slots[tail % r.slots.len()].get() };
        r.tail.store(tail.wrapping_add(1), Ordering::Release);
        Some(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_order_wraps_and_drops_when_full() {
        let (mut tx, mut rx) = ring::<u64>(4, 0);
        for i in 0..4 {
            assert!(tx.push(i));
        }
        assert!(!tx.push(99), "full");
        assert_eq!(tx.dropped(), 1);
        assert_eq!(rx.peek(), Some(0));
        assert_eq!(rx.pop(), Some(0), "peek left it in the ring");
        assert!(tx.push(4));
        assert_eq!((1..=4).map(|_| rx.pop().unwrap()).collect::<Vec<_>>(), vec![1, 2, 3, 4]);
        assert_eq!(rx.pop(), None);
    }

    #[test]
    fn slot_fills_in_place_and_commits() {
        let (mut tx, mut rx) = ring::<[u32; 4]>(1, [0; 4]);
        tx.slot().unwrap()[0] = 7;
        assert_eq!(rx.pop(), None, "not sent before commit");
        tx.slot().unwrap()[3] = 9;
        tx.commit();
        assert!(tx.slot().is_none(), "full");
        assert_eq!(rx.pop_with(|v| *v), Some([7, 0, 0, 9]));
    }

    #[test]
    fn two_threads_see_every_value_in_order() {
        let (mut tx, mut rx) = ring::<u64>(8, 0);
        let reader = std::thread::spawn(move || {
            let mut next = 0;
            while next < 100_000 {
                if let Some(v) = rx.pop() {
                    assert_eq!(v, next);
                    next += 1;
                }
            }
        });
        let mut i = 0;
        while i < 100_000 {
            if tx.push(i) {
                i += 1;
            }
        }
        reader.join().unwrap();
    }
}
