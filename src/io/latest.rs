//! A one-slot mailbox between a camera thread and the vision loop: the newest frame replaces an
//! unread older one (latest frame wins), so a slow loop never works through a queue of stale
//! frames; the replaced ones are counted.

use std::sync::{Condvar, Mutex};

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

    /// Waits for a value; `None` when the slot is closed and empty.
    pub fn take(&self) -> Option<T> {
        let mut s = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(v) = s.value.take() {
                return Some(v);
            }
            if s.closed {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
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
