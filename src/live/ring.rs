//! A single-producer single-consumer lock-free ring of `Copy` values: the
//! audio callback pushes, the pipeline thread pops. Pushing never
//! allocates, locks or waits: what does not fit is dropped and counted
//! (an overrun), never silently.
//!
//! The two ends share monotonically increasing counters, `written` (only
//! the producer stores it) and `read` (only the consumer stores it); slot
//! `i % capacity` holds item `i`. The producer publishes items with a
//! Release store of `written` after writing them, the consumer frees slots
//! with a Release store of `read` after reading them; each side loads the
//! other's counter with Acquire, so a slot is never read before it is
//! written nor overwritten before it is read.

use std::cell::UnsafeCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

struct Shared<T> {
    slots: Box<[UnsafeCell<T>]>,
    mask: usize,
    written: AtomicUsize,
    read: AtomicUsize,
    /// Pushes that did not fit whole, and the items they dropped.
    overruns: AtomicU64,
    dropped: AtomicU64,
}

// One producer writes slots the consumer does not read (and back), ordered
// by the counters (module docs).
unsafe impl<T: Send> Sync for Shared<T> {}

/// The pushing end (moves into the audio callback).
pub struct Producer<T> {
    shared: Arc<Shared<T>>,
}

/// The popping end.
pub struct Consumer<T> {
    shared: Arc<Shared<T>>,
}

/// A ring of at least `capacity` items (rounded up to a power of two).
pub fn ring<T: Copy + Default + Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let cap = capacity.max(2).next_power_of_two();
    let slots = (0..cap).map(|_| UnsafeCell::new(T::default())).collect();
    let shared = Arc::new(Shared {
        slots,
        mask: cap - 1,
        written: AtomicUsize::new(0),
        read: AtomicUsize::new(0),
        overruns: AtomicU64::new(0),
        dropped: AtomicU64::new(0),
    });
    (Producer { shared: shared.clone() }, Consumer { shared })
}

impl<T: Copy> Producer<T> {
    /// Free slots now (more may free up as the consumer pops).
    pub fn free(&self) -> usize {
        let s = &self.shared;
        let used = s.written.load(Ordering::Relaxed).wrapping_sub(s.read.load(Ordering::Acquire));
        s.slots.len() - used
    }

    /// Pushes as many of `items` as fit, in order; the rest are dropped and
    /// counted as one overrun. Returns the number pushed. No allocation, no
    /// lock, no wait.
    pub fn push<I: ExactSizeIterator<Item = T>>(&mut self, items: I) -> usize {
        let s = &self.shared;
        let total = items.len();
        let start = s.written.load(Ordering::Relaxed);
        let n = total.min(self.free());
        for (i, v) in items.take(n).enumerate() {
            // SAFETY: slots start..start+n are free (read <= start + n − cap
            // checked by `free`), and only this producer writes them.
            unsafe { *s.slots[start.wrapping_add(i) & s.mask].get() = v };
        }
        s.written.store(start.wrapping_add(n), Ordering::Release);
        if n < total {
            s.overruns.fetch_add(1, Ordering::Relaxed);
            s.dropped.fetch_add((total - n) as u64, Ordering::Relaxed);
        }
        n
    }
}

impl<T: Copy> Consumer<T> {
    /// Items waiting.
    pub fn len(&self) -> usize {
        let s = &self.shared;
        s.written.load(Ordering::Acquire).wrapping_sub(s.read.load(Ordering::Relaxed))
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends up to `max` waiting items to `out`; returns how many.
    pub fn pop_into(&mut self, out: &mut Vec<T>, max: usize) -> usize {
        let s = &self.shared;
        let start = s.read.load(Ordering::Relaxed);
        let n = self.len().min(max);
        out.reserve(n);
        for i in 0..n {
            // SAFETY: slots start..start+n were published by the producer's
            // Release store of `written`, which `len` loaded with Acquire.
            out.push(unsafe { *s.slots[start.wrapping_add(i) & s.mask].get() });
        }
        s.read.store(start.wrapping_add(n), Ordering::Release);
        n
    }

    /// Pushes that overran the ring so far, and the items they dropped.
    pub fn overruns(&self) -> (u64, u64) {
        (self.shared.overruns.load(Ordering::Relaxed), self.shared.dropped.load(Ordering::Relaxed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_around_and_counts_overruns() {
        let (mut p, mut c) = ring::<u32>(5);
        assert_eq!(p.free(), 8);
        let mut out = Vec::new();
        let mut next = 0u32;
        let mut want = Vec::new();
        for round in 0..50 {
            let n = 1 + round % 6;
            let items: Vec<u32> = (next..next + n as u32).collect();
            next += n as u32;
            assert_eq!(p.push(items.iter().copied()), n);
            want.extend(items);
            c.pop_into(&mut out, 3 + round % 4);
            if round % 5 == 4 {
                c.pop_into(&mut out, usize::MAX);
            }
        }
        c.pop_into(&mut out, usize::MAX);
        assert_eq!(out, want);
        assert_eq!(c.overruns(), (0, 0));
        // Full: 8 fit, 4 are dropped and counted once.
        assert_eq!(p.push(0..12u32), 8);
        assert_eq!(c.overruns(), (1, 4));
        assert_eq!(p.push(0..1u32), 0);
        assert_eq!(c.overruns(), (2, 5));
        out.clear();
        c.pop_into(&mut out, usize::MAX);
        assert_eq!(out, (0..8).collect::<Vec<_>>());
        assert!(c.is_empty());
    }

    #[test]
    fn two_threads_see_every_item_in_order() {
        let (mut p, mut c) = ring::<usize>(64);
        let n = 200_000usize;
        let t = std::thread::spawn(move || {
            let mut i = 0usize;
            while i < n {
                let k = p.free().min(n - i).min(7);
                i += p.push(i..i + k);
            }
        });
        let mut out = Vec::new();
        while out.len() < n {
            if c.pop_into(&mut out, 13) == 0 {
                std::thread::yield_now();
            }
        }
        t.join().unwrap();
        assert!(out.iter().enumerate().all(|(i, &v)| v == i));
        assert_eq!(c.overruns(), (0, 0));
    }
}
