//! A one-line progress display on stderr, shown only when stderr is a terminal.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub(crate) struct Progress {
    enabled: bool,
    label: &'static str,
    total: Option<usize>,
    start: Instant,
    last_draw: Option<Instant>,
    drawn: bool,
}

impl Progress {
    pub(crate) fn new(label: &'static str, total: Option<usize>) -> Self {
        Self {
            enabled: std::io::stderr().is_terminal(),
            label,
            total,
            start: Instant::now(),
            last_draw: None,
            drawn: false,
        }
    }

    /// Redraws at most ten times a second.
    pub(crate) fn tick(&mut self, done: usize) {
        if !self.enabled
            || self
                .last_draw
                .is_some_and(|t| t.elapsed() < Duration::from_millis(100))
        {
            return;
        }
        self.last_draw = Some(Instant::now());
        let rate = done as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let line = match self.total {
            Some(t) if t > 0 => {
                let width = 30;
                let filled = (done * width / t).min(width);
                format!(
                    "\r{} [{}{}] {done}/{t} frames, {rate:.1} fps",
                    self.label,
                    "#".repeat(filled),
                    "-".repeat(width - filled)
                )
            }
            _ => format!("\r{} {done} frames, {rate:.1} fps", self.label),
        };
        let mut err = std::io::stderr().lock();
        let _ = err.write_all(line.as_bytes());
        let _ = err.flush();
        self.drawn = true;
    }

    /// Clears the line so that a warning or the end of the run prints cleanly.
    pub(crate) fn clear(&mut self) {
        if self.enabled && self.drawn {
            let _ = write!(std::io::stderr().lock(), "\r\x1b[2K");
            self.drawn = false;
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.clear();
    }
}
