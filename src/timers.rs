//! Stage timers: one named, accumulated wall time per stage of the step.

use std::time::{Duration, Instant};

/// Accumulated wall time per named stage, in the order stages first ran.
#[derive(Debug, Clone, Default)]
pub struct StageTimers {
    stages: Vec<(&'static str, Duration)>,
}

impl StageTimers {
    /// Run `f` and add its wall time to stage `name`.
    #[inline]
    pub fn time<T>(&mut self, name: &'static str, f: impl FnOnce() -> T) -> T {
        let t0 = Instant::now();
        let r = f();
        self.add(name, t0.elapsed());
        r
    }

    /// Add `d` to stage `name`.
    pub fn add(&mut self, name: &'static str, d: Duration) {
        match self.stages.iter_mut().find(|(n, _)| *n == name) {
            Some((_, t)) => *t += d,
            None => self.stages.push((name, d)),
        }
    }

    /// Add all of another set of timers.
    pub fn merge(&mut self, other: &StageTimers) {
        for (n, d) in &other.stages {
            self.add(n, *d);
        }
    }

    /// `(name, seconds)` per stage.
    pub fn seconds(&self) -> Vec<(&'static str, f64)> {
        self.stages.iter().map(|(n, d)| (*n, d.as_secs_f64())).collect()
    }

    /// [`StageTimers::seconds`] with owned names (a summary's form).
    pub fn seconds_owned(&self) -> Vec<(String, f64)> {
        self.stages.iter().map(|(n, d)| (n.to_string(), d.as_secs_f64())).collect()
    }

    /// Total over stages, s.
    pub fn total(&self) -> f64 {
        self.stages.iter().map(|(_, d)| d.as_secs_f64()).sum()
    }

    /// A table for the terminal.
    pub fn table(&self) -> String {
        let total = self.total().max(1e-300);
        let mut s = String::from("stage            time [s]   share\n");
        for (n, t) in self.seconds() {
            s += &format!("{n:<16} {t:>9.3}  {:>5.1} %\n", 100.0 * t / total);
        }
        s
    }
}
