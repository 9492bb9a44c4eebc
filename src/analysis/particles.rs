//! Particle-level statistics (ANALYSES.md 5): means split by the local solids
//! fraction, and the time-averaged per-column mean of a particle value.
//!
//! Choices:
//! - A particle is dense when its local `phi > threshold` (strict, as the
//!   cluster edge test), dilute otherwise. A particle with a NaN value is left
//!   out everywhere; one with a NaN local `phi` counts in `all` only.
//! - The standard errors are iid over particle samples. Particles of one
//!   snapshot are correlated (clusters move together), so pass samples from
//!   well-separated snapshots, or batch the per-snapshot means with
//!   [`super::stats::batch_means`], before reading `se` as an uncertainty.
//! - [`CellMeanMap`] averages over all samples that land in a column (a
//!   particle-weighted time average), not a mean of per-snapshot means, so
//!   columns rarely visited weigh their few samples fully.

use super::stats::{mean_se, MeanSe};
use serde::{Deserialize, Serialize};

/// Means over all, dense and dilute particles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SplitStats {
    /// All particles with a finite value.
    pub all: MeanSe,
    /// Those with local `phi > threshold`.
    pub dense: MeanSe,
    /// Those with local `phi <= threshold`.
    pub dilute: MeanSe,
}

/// Split per-particle `values` (any unit) by `local_phi` at `threshold`
/// (module docs).
///
/// # Panics
/// If the two slices differ in length.
pub fn split_by_phi(values: &[f64], local_phi: &[f64], threshold: f64) -> SplitStats {
    assert_eq!(values.len(), local_phi.len(), "values and local_phi lengths");
    let (mut all, mut dense, mut dilute) = (Vec::new(), Vec::new(), Vec::new());
    for (&v, &p) in values.iter().zip(local_phi) {
        if v.is_nan() {
            continue;
        }
        all.push(v);
        if p > threshold {
            dense.push(v);
        } else if p <= threshold {
            dilute.push(v);
        }
    }
    SplitStats {
        all: mean_se(&all),
        dense: mean_se(&dense),
        dilute: mean_se(&dilute),
    }
}

/// Sum and count of a per-particle value per projected x-z column
/// (`i + nx k`), for a time-averaged map such as the particle `k_mt`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellMeanMap {
    /// Columns in x.
    pub nx: usize,
    /// Rows in z.
    pub nz: usize,
    /// Sum of the values per column, in the unit of the values.
    pub sum: Vec<f64>,
    /// Samples per column.
    pub count: Vec<u64>,
    /// Samples not counted: non-finite value or column out of range.
    pub dropped: u64,
}

impl CellMeanMap {
    /// An empty map of `nx` by `nz` columns.
    pub fn new(nx: usize, nz: usize) -> Self {
        CellMeanMap {
            nx,
            nz,
            sum: vec![0.0; nx * nz],
            count: vec![0; nx * nz],
            dropped: 0,
        }
    }

    /// Add one sample in column `(i, k)`; a non-finite value or an index out
    /// of range is counted in `dropped` instead.
    pub fn add(&mut self, i: usize, k: usize, value: f64) {
        if i >= self.nx || k >= self.nz || !value.is_finite() {
            self.dropped += 1;
            return;
        }
        let c = i + self.nx * k;
        self.sum[c] += value;
        self.count[c] += 1;
    }

    /// Mean per column, NaN where no sample landed.
    pub fn mean(&self) -> Vec<f64> {
        self.sum
            .iter()
            .zip(&self.count)
            .map(|(&s, &n)| if n > 0 { s / n as f64 } else { f64::NAN })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_by_phi_by_hand() {
        let v = [1.0, 2.0, 3.0, 4.0, f64::NAN, 6.0];
        let p = [0.1, 0.2, 0.3, 0.5, 0.5, f64::NAN];
        let s = split_by_phi(&v, &p, 0.2);
        // dense: 3, 4 (0.2 itself is dilute); dilute: 1, 2; the NaN value
        // is dropped; the NaN phi counts in `all` only.
        assert_eq!((s.all.n, s.dense.n, s.dilute.n), (5, 2, 2));
        assert!((s.all.mean - 16.0 / 5.0).abs() < 1e-15);
        assert_eq!(s.dense.mean, 3.5);
        assert_eq!(s.dilute.mean, 1.5);
        // Two samples a, b: se = |a - b| / 2 = 0.5.
        assert!((s.dense.se - 0.5).abs() < 1e-15);
        let e = split_by_phi(&[], &[], 0.2);
        assert!(e.all.mean.is_nan() && e.dense.n == 0);
    }

    #[test]
    fn cell_mean_map_averages_per_column() {
        let mut m = CellMeanMap::new(2, 2);
        m.add(0, 0, 1.0);
        m.add(0, 0, 3.0);
        m.add(1, 1, 5.0);
        m.add(2, 0, 9.0);
        m.add(0, 1, f64::NAN);
        let mean = m.mean();
        assert_eq!(mean[0], 2.0);
        assert!(mean[1].is_nan() && mean[2].is_nan());
        assert_eq!(mean[3], 5.0);
        assert_eq!(m.dropped, 2);
        assert!(CellMeanMap::new(0, 0).mean().is_empty());
    }
}
