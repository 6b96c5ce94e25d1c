//! Progress on long work: a bar on a terminal, a log line every 10 % otherwise (CI logs).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Progress of a job of a known number of steps.
pub struct Progress {
    bar: Option<ProgressBar>,
    label: String,
    total: u64,
    done: u64,
    next_report: u64,
    last_report: Instant,
    quiet: bool,
}

impl Progress {
    /// Starts reporting `label` over `total` steps; `quiet` reports nothing.
    pub fn new(label: &str, total: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template(
                    "{msg:>10} [{bar:40}] {pos}/{len} {per_sec} eta {eta}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_message(label.to_owned());
            b
        });
        Self {
            bar,
            label: label.to_owned(),
            total,
            done: 0,
            next_report: (total / 10).max(1),
            last_report: Instant::now(),
            quiet,
        }
    }

    /// Counts `n` more steps done.
    pub fn inc(&mut self, n: u64) {
        self.done += n;
        if let Some(b) = &self.bar {
            b.inc(n);
        } else if !self.quiet
            && (self.done >= self.next_report
                || self.last_report.elapsed() > Duration::from_secs(10))
        {
            eprintln!("{}: {}/{}", self.label, self.done, self.total);
            self.next_report = self.done + (self.total / 10).max(1);
            self.last_report = Instant::now();
        }
    }

    /// Ends the bar (the caller prints its own summary).
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
