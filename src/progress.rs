//! Progress on rank 0: a self-overwriting line on a terminal, plain lines otherwise; every
//! `output.progress_every` steps, or by the clock when that is 0.

use std::io::{IsTerminal, Write};
use std::time::Instant;

pub struct Progress {
    start: Instant,
    last: Instant,
    tty: bool,
    interval: f64,
    first_step: u64,
    total: u64,
    /// Print every this many steps (0: by the clock).
    every: u64,
    /// The step of the last line, so the final forced line is not a repeat.
    printed: Option<u64>,
    pub enabled: bool,
}

impl Progress {
    pub fn new(first_step: u64, total: u64, every: u64, enabled: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        Progress {
            start: Instant::now(),
            last: Instant::now(),
            tty,
            interval: if tty { 0.5 } else { 10.0 },
            first_step,
            total,
            every,
            printed: None,
            enabled,
        }
    }

    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Prints when due (or `force`); `headline` is e.g. "T = 1.001 +- 0.002". True if printed.
    pub fn tick(&mut self, step: u64, headline: &dyn Fn() -> String, force: bool) -> bool {
        if !self.enabled {
            return false;
        }
        let due = if self.every > 0 {
            step.is_multiple_of(self.every)
        } else {
            self.last.elapsed().as_secs_f64() >= self.interval
        };
        if (!force && !due) || self.printed == Some(step) {
            if force && self.tty {
                let _ = writeln!(std::io::stderr());
            }
            return false;
        }
        self.printed = Some(step);
        self.last = Instant::now();
        let el = self.elapsed();
        let done = step.saturating_sub(self.first_step) as f64;
        let rate = if el > 0.0 { done / el } else { 0.0 };
        let left = self.total.saturating_sub(step) as f64;
        // No ETA before a step has been timed, none left when nothing is.
        let eta = if left == 0.0 {
            "ETA 0 s".to_string()
        } else if rate > 0.0 {
            format!("ETA {:.0} s", left / rate)
        } else {
            "ETA unknown".to_string()
        };
        let line = format!(
            "step {step}/{}  {rate:.0} steps/s  {eta}  {}",
            self.total,
            headline()
        );
        let mut e = std::io::stderr();
        if self.tty {
            let _ = write!(e, "\r\x1b[2K{line}");
            if force {
                let _ = writeln!(e);
            }
        } else {
            let _ = writeln!(e, "{line}");
        }
        let _ = e.flush();
        true
    }
}
