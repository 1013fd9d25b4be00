//! Progress for a person: a bar with rate and ETA on a terminal, plain log lines (every 10 % or 30 s) otherwise.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use plugflow_sim::thermo::ThermoSample;

pub struct Progress {
    bar: Option<ProgressBar>,
    log: bool,
    started: Instant,
    last_log: Instant,
    next_fraction: f64,
    last_kt: f64,
}

impl Progress {
    pub fn new(total: u64, quiet: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (!quiet && terminal).then(|| {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps, {per_sec}, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            log: !quiet && !terminal,
            started: now,
            last_log: now,
            next_fraction: 0.1,
            last_kt: f64::NAN,
        }
    }

    pub fn finish(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Progress {
    pub fn thermo(&mut self, s: &ThermoSample) {
        self.last_kt = s.kt;
        if let Some(bar) = &self.bar {
            bar.set_message(format!("kT {:.4} p {:.3}", s.kt, s.pressure));
        }
    }

    pub fn warn(&mut self, message: &str) {
        // Warnings are shown even with --quiet: they are about the validity of the results.
        match &self.bar {
            Some(bar) => bar.println(format!("warning: {message}")),
            None => eprintln!("warning: {message}"),
        }
    }

    pub fn progress(&mut self, done: u64, total: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
        } else if self.log {
            let fraction = done as f64 / total as f64;
            if fraction >= self.next_fraction
                || self.last_log.elapsed() > Duration::from_secs(30)
                || done == total
            {
                let elapsed = self.started.elapsed().as_secs_f64();
                let rate = done as f64 / elapsed;
                let eta = (total - done) as f64 / rate;
                eprintln!(
                    "step {done}/{total} ({:.0} %), {rate:.1} steps/s, ETA {eta:.0} s, kT {:.4}",
                    100.0 * fraction,
                    self.last_kt
                );
                self.last_log = Instant::now();
                while self.next_fraction <= fraction {
                    self.next_fraction += 0.1;
                }
            }
        }
    }
}
