//! Sample statistics: mean with standard error (independent samples and batch
//! means of a correlated series), histograms with a pdf, and a steadiness test.
//!
//! Conventions:
//! - A [`MeanSe`] of no samples has `mean = NaN`; with fewer than two samples
//!   (or batches) `se = NaN`: an uncertainty that cannot be estimated is
//!   reported as unknown, never as zero.
//! - Non-finite inputs are not filtered here; callers pass the samples they
//!   mean (the cluster and particle summaries drop NaN before calling).

use serde::{Deserialize, Serialize};

/// A mean with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSe {
    /// Sample mean, in the unit of the samples; NaN when `n == 0`.
    pub mean: f64,
    /// Standard error of the mean, in the unit of the samples; NaN when `n < 2`.
    pub se: f64,
    /// Number of independent samples the standard error rests on (for
    /// [`batch_means`]: the number of batches).
    pub n: usize,
}

impl MeanSe {
    /// The value of no samples: NaN mean and standard error, `n = 0`.
    pub const EMPTY: MeanSe = MeanSe {
        mean: f64::NAN,
        se: f64::NAN,
        n: 0,
    };
}

/// Mean and iid standard error `s / sqrt(n)`, with `s` the sample standard
/// deviation (divisor `n - 1`). `n < 2` gives `se = NaN`.
pub fn mean_se(x: &[f64]) -> MeanSe {
    let n = x.len();
    if n == 0 {
        return MeanSe::EMPTY;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let se = if n < 2 {
        f64::NAN
    } else {
        let ss: f64 = x.iter().map(|v| (v - mean) * (v - mean)).sum();
        (ss / (n - 1) as f64 / n as f64).sqrt()
    };
    MeanSe { mean, se, n }
}

/// Mean and standard error of a correlated time series by batch means.
///
/// The series is cut into `n_batches` contiguous batches of equal length
/// `b = len / n_batches`; the remainder `len - b n_batches` is dropped from the
/// *start* of the series, the end closest to the start-up transient, so the
/// kept samples are the latest ones. The standard error is the iid standard
/// error of the batch means, valid when a batch is much longer than the
/// series' correlation time (then the batch means are nearly independent).
/// `n` in the result is the number of batches.
///
/// With `n_batches < 2` or fewer samples than batches the mean is that of the
/// whole series (NaN if empty) and `se = NaN`.
pub fn batch_means(x: &[f64], n_batches: usize) -> MeanSe {
    if n_batches < 2 || x.len() < n_batches {
        let m = mean_se(x);
        return MeanSe {
            mean: m.mean,
            se: f64::NAN,
            n: usize::from(!x.is_empty()),
        };
    }
    let b = x.len() / n_batches;
    let start = x.len() - b * n_batches;
    let means: Vec<f64> = x[start..].chunks_exact(b).map(|c| c.iter().sum::<f64>() / b as f64).collect();
    mean_se(&means)
}

/// A histogram on `[lo, hi]` with equal bins, linear or logarithmic.
///
/// Bins are half open, `[e_i, e_{i+1})`, except the last, which also takes
/// `x == hi`, so "inside" means `lo <= x <= hi`. Values below `lo` (and, for a
/// log histogram, values `<= 0`) count in `below`, values above `hi` in
/// `above`, NaN in `nan`. `total` counts every non-NaN value added
/// (`below + above + sum(counts)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Lower edge, in the unit of the values.
    pub lo: f64,
    /// Upper edge, in the unit of the values.
    pub hi: f64,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// Values below `lo`.
    pub below: u64,
    /// Values above `hi`.
    pub above: u64,
    /// All non-NaN values added.
    pub total: u64,
    /// NaN values added (in no bin and not in `total`).
    pub nan: u64,
    /// Bins equal in `ln x` instead of `x`.
    pub log: bool,
}

impl Histogram {
    /// A linear histogram of `bins` equal bins on `[lo, hi]`.
    ///
    /// # Panics
    /// If `bins == 0` or not `lo < hi` (both finite): a programming error.
    pub fn new(lo: f64, hi: f64, bins: usize) -> Self {
        assert!(bins > 0, "histogram needs at least one bin");
        assert!(
            lo.is_finite() && hi.is_finite() && lo < hi,
            "histogram needs finite lo < hi, got [{lo}, {hi}]"
        );
        Histogram {
            lo,
            hi,
            counts: vec![0; bins],
            below: 0,
            above: 0,
            total: 0,
            nan: 0,
            log: false,
        }
    }

    /// A histogram of `bins` bins equal in `ln x` on `[lo, hi]` (for the
    /// particle Reynolds number, which spans decades).
    ///
    /// # Panics
    /// If `bins == 0` or not `0 < lo < hi` (both finite).
    pub fn new_log(lo: f64, hi: f64, bins: usize) -> Self {
        assert!(lo > 0.0, "log histogram needs lo > 0, got {lo}");
        let mut h = Histogram::new(lo, hi, bins);
        h.log = true;
        h
    }

    /// Bin edges, `bins + 1` values from `lo` to `hi`.
    pub fn edges(&self) -> Vec<f64> {
        let n = self.counts.len();
        (0..=n)
            .map(|i| {
                let f = i as f64 / n as f64;
                if i == n {
                    self.hi
                } else if self.log {
                    self.lo * (self.hi / self.lo).powf(f)
                } else {
                    self.lo + (self.hi - self.lo) * f
                }
            })
            .collect()
    }

    /// Count one value.
    pub fn add(&mut self, x: f64) {
        if x.is_nan() {
            self.nan += 1;
            return;
        }
        self.total += 1;
        if x < self.lo || (self.log && x <= 0.0) {
            self.below += 1;
            return;
        }
        if x > self.hi {
            self.above += 1;
            return;
        }
        let n = self.counts.len();
        let f = if self.log {
            (x / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (x - self.lo) / (self.hi - self.lo)
        };
        let i = ((f * n as f64) as usize).min(n - 1);
        self.counts[i] += 1;
    }

    /// `(bin centre, pdf)` per bin. The pdf is per unit of the value (also for
    /// a log histogram), normalised by `total`, so `sum(pdf * width)` is the
    /// fraction of the values inside `[lo, hi]`. A log histogram's bin centre
    /// is the geometric mean of its edges. With no values the pdf is 0.
    pub fn density(&self) -> Vec<(f64, f64)> {
        let e = self.edges();
        let tot = self.total as f64;
        self.counts
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let centre = if self.log {
                    (e[i] * e[i + 1]).sqrt()
                } else {
                    0.5 * (e[i] + e[i + 1])
                };
                let pdf = if self.total == 0 {
                    0.0
                } else {
                    c as f64 / (tot * (e[i + 1] - e[i]))
                };
                (centre, pdf)
            })
            .collect()
    }

    /// The density as CSV, header `centre,pdf`.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("centre,pdf\n");
        for (c, p) in self.density() {
            s.push_str(&format!("{c:e},{p:e}\n"));
        }
        s
    }
}

/// The verdict of [`is_steady`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Steadiness {
    /// Batch-means mean and standard error of the first half.
    pub first: MeanSe,
    /// Batch-means mean and standard error of the second half.
    pub second: MeanSe,
    /// `(second.mean - first.mean) / |mean of both|`, dimensionless (NaN when
    /// the overall mean is 0).
    pub drift: f64,
    /// `sqrt(first.se^2 + second.se^2)`, in the unit of the series.
    pub combined_se: f64,
    /// `|second.mean - first.mean| < 3 combined_se`; false when the standard
    /// error is unknown (too few samples to judge is not "steady").
    pub steady: bool,
}

/// Steadiness of a time series (solids holdup, outlet flux) taken after the
/// averaging start: the series is split into halves (an odd first sample is
/// dropped so the halves are equal), each half gets a batch-means mean and
/// standard error with `n_batches` batches, and the series is steady when the
/// two means differ by less than 3 combined standard errors (a drift smaller
/// than the noise can resolve at about 99.7 % confidence for Gaussian
/// batch means).
pub fn is_steady(series: &[f64], n_batches: usize) -> Steadiness {
    let half = series.len() / 2;
    let start = series.len() - 2 * half;
    let first = batch_means(&series[start..start + half], n_batches);
    let second = batch_means(&series[start + half..], n_batches);
    let diff = second.mean - first.mean;
    let overall = 0.5 * (first.mean + second.mean);
    let drift = if overall != 0.0 { diff / overall.abs() } else { f64::NAN };
    let combined_se = (first.se * first.se + second.se * second.se).sqrt();
    let steady = combined_se.is_finite() && diff.abs() < 3.0 * combined_se;
    Steadiness {
        first,
        second,
        drift,
        combined_se,
        steady,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn mean_se_by_hand() {
        // 1, 2, 3, 4: mean 2.5, s^2 = 5/3, se = sqrt(5/12). Exact arithmetic
        // up to a few ulps.
        let m = mean_se(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.n, 4);
        assert!((m.mean - 2.5).abs() < 1e-15);
        assert!((m.se - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn empty_and_single_inputs_give_nan_not_panic() {
        let e = mean_se(&[]);
        assert!(e.mean.is_nan() && e.se.is_nan() && e.n == 0);
        let one = mean_se(&[3.0]);
        assert_eq!(one.mean, 3.0);
        assert!(one.se.is_nan());
        let b = batch_means(&[], 4);
        assert!(b.mean.is_nan() && b.se.is_nan() && b.n == 0);
        let s = is_steady(&[], 4);
        assert!(!s.steady);
    }

    #[test]
    fn batch_means_drops_remainder_at_start() {
        // 11 samples, 2 batches of 5: the first sample (1000) is dropped, the
        // batches are 0..5 -> mean 2 and 5..10 -> mean 7.
        let mut x = vec![1000.0];
        x.extend((0..10).map(|i| i as f64));
        let b = batch_means(&x, 2);
        assert_eq!(b.n, 2);
        assert!((b.mean - 4.5).abs() < 1e-15);
        // Batch means 2 and 7: s = 5/sqrt(2), se = s/sqrt(2) = 2.5.
        assert!((b.se - 2.5).abs() < 1e-14);
    }

    #[test]
    fn batch_means_se_of_white_noise_matches_iid() {
        // For uncorrelated samples the two estimates agree in expectation; with
        // 20 batches the batch se has a relative scatter of about 1/sqrt(38) =
        // 16 %, so a 50 % band is a > 3-sigma test.
        let mut rng = Rng::new(7);
        let x: Vec<f64> = (0..20000).map(|_| rng.uniform()).collect();
        let iid = mean_se(&x);
        let bm = batch_means(&x, 20);
        assert!((bm.se / iid.se - 1.0).abs() < 0.5, "{} vs {}", bm.se, iid.se);
        assert!((bm.mean - 0.5).abs() < 5.0 * iid.se);
    }

    #[test]
    fn histogram_counts_edges_and_pdf() {
        let mut h = Histogram::new(0.0, 1.0, 4);
        for x in [-0.1, 0.0, 0.1, 0.25, 0.5, 0.99, 1.0, 1.5, f64::NAN] {
            h.add(x);
        }
        // 0.0 and 0.1 in bin 0, 0.25 in bin 1, 0.5 in bin 2, 0.99 and 1.0 (the
        // closed last edge) in bin 3.
        assert_eq!(h.counts, vec![2, 1, 1, 2]);
        assert_eq!((h.below, h.above, h.nan, h.total), (1, 1, 1, 8));
        let d = h.density();
        assert!((d[0].0 - 0.125).abs() < 1e-15);
        let integral: f64 = d.iter().map(|(_, p)| p * 0.25).sum();
        // 6 of the 8 non-NaN values lie inside.
        assert!((integral - 6.0 / 8.0).abs() < 1e-14);
        assert!(h.to_csv().starts_with("centre,pdf\n"));
        assert_eq!(h.to_csv().lines().count(), 5);
    }

    #[test]
    fn log_histogram_bins_by_decade() {
        let mut h = Histogram::new_log(1.0, 1000.0, 3);
        for x in [0.0, -1.0, 1.0, 5.0, 10.0, 999.0, 1000.0, 2000.0] {
            h.add(x);
        }
        assert_eq!(h.counts, vec![2, 1, 2]);
        assert_eq!((h.below, h.above), (2, 1));
        let d = h.density();
        // Geometric centre of [10, 100] is sqrt(1000).
        assert!((d[1].0 - 1000f64.sqrt()).abs() < 1e-12);
        let widths = [9.0, 90.0, 900.0];
        let integral: f64 = d.iter().zip(widths).map(|((_, p), w)| p * w).sum();
        assert!((integral - 5.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn steadiness_flags_a_ramp_and_passes_noise() {
        let mut rng = Rng::new(11);
        let noise: Vec<f64> = (0..4000).map(|_| 1.0 + 0.1 * rng.uniform()).collect();
        let s = is_steady(&noise, 10);
        // Stationary noise: a false alarm has probability ~0.3 %, and the seed
        // is fixed.
        assert!(s.steady, "{s:?}");
        assert!(s.drift.abs() < 0.01);
        let ramp: Vec<f64> = noise.iter().enumerate().map(|(i, v)| v + 1e-4 * i as f64).collect();
        let r = is_steady(&ramp, 10);
        // The ramp moves the half means by 0.2, far above their se (~1e-3).
        assert!(!r.steady, "{r:?}");
        assert!(r.drift > 0.1);
    }
}
