//! A one-slot mailbox between a camera thread and the vision loop: the newest frame replaces an
//! unread older one (latest frame wins), so a slow loop never works through a queue of stale
//! frames; the replaced ones are counted.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// What [`LatestSlot::take_timeout`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Taken<T> {
    /// A value.
    Value(T),
    /// Nothing within the wait; the slot is still open.
    TimedOut,
    /// The slot is closed and empty.
    Closed,
}

#[derive(Debug)]
struct Slot<T> {
    value: Option<T>,
    closed: bool,
    dropped: u64,
}

/// The mailbox; share it with an `Arc`.
#[derive(Debug)]
pub struct LatestSlot<T> {
    slot: Mutex<Slot<T>>,
    ready: Condvar,
}

impl<T> Default for LatestSlot<T> {
    fn default() -> Self {
        Self {
            slot: Mutex::new(Slot {
                value: None,
                closed: false,
                dropped: 0,
            }),
            ready: Condvar::new(),
        }
    }
}

impl<T> LatestSlot<T> {
    /// Puts `value` in the slot, dropping an unread one.
    pub fn put(&self, value: T) {
        let mut s = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        if s.value.replace(value).is_some() {
            s.dropped += 1;
        }
        self.ready.notify_one();
    }

    /// No more values will come; `take` returns `None` once the slot is empty.
    pub fn close(&self) {
        let mut s = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        s.closed = true;
        self.ready.notify_all();
    }

    /// Waits for a value until `deadline` (forever without one); `on_take` runs while the slot
    /// is still locked, once a value is taken.
    fn wait(&self, deadline: Option<Instant>, on_take: impl FnOnce()) -> Taken<T> {
        let mut s = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(v) = s.value.take() {
                on_take();
                return Taken::Value(v);
            }
            if s.closed {
                return Taken::Closed;
            }
            s = match deadline {
                None => self.ready.wait(s).unwrap_or_else(|e| e.into_inner()),
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return Taken::TimedOut;
                    }
                    self.ready
                        .wait_timeout(s, d - now)
                        .unwrap_or_else(|e| e.into_inner())
                        .0
                }
            };
        }
    }

    /// Waits for a value; `None` when the slot is closed and empty.
    pub fn take(&self) -> Option<T> {
        match self.wait(None, || {}) {
            Taken::Value(v) => Some(v),
            _ => None,
        }
    }

    /// Waits up to `timeout` for a value (no limit beyond what the clock can hold).
    pub fn take_timeout(&self, timeout: Duration) -> Taken<T> {
        self.wait(Instant::now().checked_add(timeout), || {})
    }

    /// [`take`](Self::take), counting the value into `taken` before the slot is released, so
    /// that a value is always either in the slot or counted (for a flush to wait on).
    pub fn take_counting(&self, taken: &AtomicU64) -> Option<T> {
        match self.wait(None, || {
            taken.fetch_add(1, Ordering::Relaxed);
        }) {
            Taken::Value(v) => Some(v),
            _ => None,
        }
    }

    /// Whether a value waits in the slot.
    pub fn has_value(&self) -> bool {
        self.slot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .value
            .is_some()
    }

    /// Values replaced before they were read.
    pub fn dropped(&self) -> u64 {
        self.slot.lock().unwrap_or_else(|e| e.into_inner()).dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn the_newest_value_wins_and_the_rest_are_counted() {
        let slot = LatestSlot::default();
        slot.put(1);
        slot.put(2);
        slot.put(3);
        assert_eq!(slot.take(), Some(3));
        assert_eq!(slot.dropped(), 2);
        slot.close();
        assert_eq!(slot.take(), None);
    }

    #[test]
    fn a_timed_take_tells_silence_from_the_end() {
        let slot = LatestSlot::default();
        let t = Instant::now();
        assert_eq!(
            slot.take_timeout(Duration::from_millis(30)),
            Taken::TimedOut
        );
        assert!(t.elapsed() >= Duration::from_millis(30));
        slot.put(5);
        assert_eq!(slot.take_timeout(Duration::from_secs(5)), Taken::Value(5));
        slot.close();
        assert_eq!(slot.take_timeout(Duration::from_secs(5)), Taken::Closed);
    }

    #[test]
    fn a_slow_reader_sees_increasing_values_and_the_last_one() {
        let slot = Arc::new(LatestSlot::default());
        let writer = {
            let slot = slot.clone();
            std::thread::spawn(move || {
                for i in 0..200u32 {
                    slot.put(i);
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
                slot.close();
            })
        };
        let mut seen = Vec::new();
        while let Some(v) = slot.take() {
            seen.push(v);
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        writer.join().expect("writer");
        assert!(seen.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(seen.last(), Some(&199));
        assert_eq!(seen.len() as u64 + slot.dropped(), 200);
    }
}
