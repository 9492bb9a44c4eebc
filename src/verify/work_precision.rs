//! Work–precision studies (issue 7): error against cost, one line per
//! method, each point labelled with its setting.
//!
//! A study is a set of [`Line`]s (a method: a scheme, a contact law, a
//! kernel), each a list of [`Point`]s (one setting: a step, a grid, a
//! tolerance) with the error it reached and what it cost. Cost is the wall
//! time of the run, the median of [`timed`]'s repeats (timings are noisy;
//! the median of an odd count is robust to one slow repeat). The study
//! writes a CSV (`<stem>.csv`: line, setting, cost_s, error and any extra
//! columns) and a log–log SVG chart (`<stem>.svg`) that the validation
//! report embeds.
//!
//! [`Study::cheapest_within`] names the cheapest point whose error lies
//! within a relative band of the finest (the reference) point of its study,
//! the "cheapest adequate setting" the closing notes quote.

use crate::output::plot::{Plot, Series, Style};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One setting of one method.
#[derive(Debug, Clone)]
pub struct Point {
    /// The setting, as it is labelled on the chart (e.g. `dt=t_c/20`).
    pub setting: String,
    /// Median wall time of the run, s.
    pub cost_s: f64,
    /// The error measure of the study (its unit in [`Study::error_label`]).
    pub error: f64,
    /// Further measured values written as CSV columns (name, value).
    pub extra: Vec<(String, f64)>,
}

/// One method: a line on the chart.
#[derive(Debug, Clone)]
pub struct Line {
    pub method: String,
    pub points: Vec<Point>,
}

/// A study: one chart.
#[derive(Debug, Clone)]
pub struct Study {
    pub title: String,
    /// The error axis label, with its unit or "relative".
    pub error_label: String,
    pub lines: Vec<Line>,
}

/// Run `f` `repeats` times (at least once) and return the last result and
/// the median wall time, s.
pub fn timed<T>(repeats: usize, mut f: impl FnMut() -> Result<T, String>) -> Result<(T, f64), String> {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        last = Some(f()?);
        times.push(t0.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let n = times.len();
    let median = if n % 2 == 1 {
        times[n / 2]
    } else {
        0.5 * (times[n / 2 - 1] + times[n / 2])
    };
    Ok((last.expect("at least one repeat"), median))
}

impl Study {
    pub fn new(title: impl Into<String>, error_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            error_label: error_label.into(),
            lines: Vec::new(),
        }
    }

    /// The line called `method`, created when absent.
    pub fn line(&mut self, method: &str) -> &mut Line {
        if let Some(i) = self.lines.iter().position(|l| l.method == method) {
            return &mut self.lines[i];
        }
        self.lines.push(Line {
            method: method.to_string(),
            points: Vec::new(),
        });
        self.lines.last_mut().unwrap()
    }

    /// Add a point to the line `method`.
    pub fn push(&mut self, method: &str, setting: impl Into<String>, cost_s: f64, error: f64) -> &mut Point {
        let line = self.line(method);
        line.points.push(Point {
            setting: setting.into(),
            cost_s,
            error,
            extra: Vec::new(),
        });
        line.points.last_mut().unwrap()
    }

    /// The cheapest point (method, point) whose error is at most
    /// `(1 + rel) * reference_error + abs`: the cheapest adequate setting.
    pub fn cheapest_within(&self, reference_error: f64, rel: f64, abs: f64) -> Option<(&str, &Point)> {
        self.lines
            .iter()
            .flat_map(|l| l.points.iter().map(move |p| (l.method.as_str(), p)))
            .filter(|(_, p)| p.error.is_finite() && p.error <= (1.0 + rel) * reference_error + abs)
            .min_by(|a, b| a.1.cost_s.total_cmp(&b.1.cost_s))
    }

    /// The CSV text: `line,setting,cost_s,error` and the extra columns of
    /// the first point that has them (in that order; absent values empty).
    pub fn csv(&self) -> String {
        let mut names: Vec<String> = Vec::new();
        for p in self.lines.iter().flat_map(|l| &l.points) {
            for (n, _) in &p.extra {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
        let mut s = String::from("line,setting,cost_s,error");
        for n in &names {
            s.push(',');
            s.push_str(n);
        }
        s.push('\n');
        for l in &self.lines {
            for p in &l.points {
                let _ = write!(s, "{},{},{:.6e},{:.6e}", l.method, p.setting, p.cost_s, p.error);
                for n in &names {
                    s.push(',');
                    if let Some((_, v)) = p.extra.iter().find(|(m, _)| m == n) {
                        let _ = write!(s, "{v:.6e}");
                    }
                }
                s.push('\n');
            }
        }
        s
    }

    /// The log–log chart: error against wall time, one line per method,
    /// each point labelled with its setting.
    pub fn plot(&self) -> Plot {
        let mut plot = Plot::new(self.title.clone(), "wall time per run [s]", self.error_label.clone()).log_log();
        for l in &self.lines {
            let pts = l.points.iter().map(|p| (p.cost_s, p.error)).collect();
            let labels = l.points.iter().map(|p| p.setting.clone()).collect();
            plot = plot.with(Series::new(l.method.clone(), pts, Style::LineMarkers).labelled(labels));
        }
        plot
    }

    /// Write `<stem>.csv` and `<stem>.svg` under `dir`; returns both paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let csv = dir.join(format!("{stem}.csv"));
        crate::output::write_atomic(&csv, self.csv().as_bytes()).map_err(|e| format!("{}: {e}", csv.display()))?;
        let svg = dir.join(format!("{stem}.svg"));
        self.plot().write(&svg).map_err(|e| format!("{}: {e}", svg.display()))?;
        Ok(vec![csv, svg])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study() -> Study {
        let mut s = Study::new("dem step", "relative restitution error");
        s.push("windowed", "t_c/10", 0.01, 0.02);
        s.push("windowed", "t_c/50", 0.05, 0.004).extra.push(("e".into(), 0.5));
        s.push("classic", "t_c/10", 0.012, 0.03);
        s.push("classic", "t_c/100", 0.1, 0.0039);
        s
    }

    #[test]
    fn cheapest_within_picks_the_cheapest_adequate_point() {
        let s = study();
        let (m, p) = s.cheapest_within(0.0039, 0.05, 0.0).unwrap();
        assert_eq!((m, p.setting.as_str()), ("windowed", "t_c/50"));
        let (m, p) = s.cheapest_within(0.0039, 10.0, 0.0).unwrap();
        assert_eq!((m, p.setting.as_str()), ("windowed", "t_c/10"));
        assert!(s.cheapest_within(0.001, 0.0, 0.0).is_none());
    }

    #[test]
    fn csv_and_chart_hold_every_point() {
        let s = study();
        let csv = s.csv();
        assert_eq!(csv.lines().next(), Some("line,setting,cost_s,error,e"));
        assert_eq!(csv.lines().count(), 5);
        assert!(csv.contains("windowed,t_c/50,5.000000e-2,4.000000e-3,5.000000e-1"));
        let svg = s.plot().svg();
        assert!(svg.contains(">t_c/100</text>") && svg.contains(">classic</text>"));
    }

    #[test]
    fn timed_returns_the_median_and_the_result() {
        let mut n = 0;
        let (v, t) = timed(3, || {
            n += 1;
            Ok(n)
        })
        .unwrap();
        assert_eq!(v, 3);
        assert!(t >= 0.0);
    }
}
