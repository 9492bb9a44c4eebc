//! The `[analysis]` section: what a run samples while it goes and analyses
//! at the end (the riser post-processing of ANALYSES.md).
//!
//! ```toml
//! [analysis]
//! start = 0.5             # s: averages, snapshots and steadiness begin here
//! sample_every = 1        # gas steps between samples of the time averages
//! snapshot_every = 20     # gas steps between cluster and particle analyses
//! reactant = "ozone"      # species of the K_ov fit (default: the first with k_r > 0)
//! tracer = "tracer"       # species recorded at the outlet for the RTD
//! fit_start = 0.2         # m: lowest row of the K_ov fit
//! fit_end = 1.45          # m: highest row (default: 2 cells below the outlet)
//! dense_phi = 0.2         # local phi above which a particle counts as dense
//! clusters = { phi_edge = 0.2, phi_core = 0.4, min_area = 60e-6 }
//! ```

use super::{check_range, CaseError, GasSection};
use serde::Deserialize;

/// The `[analysis]` part of a case.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSection {
    /// Start of the averaging, s.
    #[serde(default)]
    pub start: f64,
    #[serde(default = "one")]
    pub sample_every: u64,
    #[serde(default = "twenty")]
    pub snapshot_every: u64,
    pub reactant: Option<String>,
    pub tracer: Option<String>,
    /// m
    #[serde(default = "fit_start")]
    pub fit_start: f64,
    /// m
    pub fit_end: Option<f64>,
    #[serde(default = "dense")]
    pub dense_phi: f64,
    #[serde(default)]
    pub clusters: ClusterSpec,
}

/// Cluster thresholds (ANALYSES.md section 4).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterSpec {
    /// Every cell of a cluster has a projected phi above this.
    #[serde(default = "dense")]
    pub phi_edge: f64,
    /// A cluster holds at least one cell above this.
    #[serde(default = "core")]
    pub phi_core: f64,
    /// Smallest projected area, m^2.
    #[serde(default = "min_area")]
    pub min_area: f64,
}

impl Default for ClusterSpec {
    fn default() -> Self {
        ClusterSpec {
            phi_edge: dense(),
            phi_core: core(),
            min_area: min_area(),
        }
    }
}

fn one() -> u64 {
    1
}
fn twenty() -> u64 {
    20
}
fn fit_start() -> f64 {
    0.2
}
fn dense() -> f64 {
    0.2
}
fn core() -> f64 {
    0.4
}
fn min_area() -> f64 {
    60e-6
}

impl AnalysisSection {
    pub fn validate(&self, key: &str, gas: Option<&GasSection>) -> Result<(), CaseError> {
        check_range(&format!("{key}.start"), self.start, 0.0, 1e4, "s")?;
        check_range(&format!("{key}.sample_every"), self.sample_every as f64, 1.0, 1e9, "gas steps")?;
        check_range(&format!("{key}.snapshot_every"), self.snapshot_every as f64, 1.0, 1e9, "gas steps")?;
        check_range(&format!("{key}.dense_phi"), self.dense_phi, 0.0, 1.0, "")?;
        let c = &self.clusters;
        check_range(&format!("{key}.clusters.phi_edge"), c.phi_edge, 0.0, 1.0, "")?;
        check_range(&format!("{key}.clusters.phi_core"), c.phi_core, c.phi_edge, 1.0, "")?;
        check_range(&format!("{key}.clusters.min_area"), c.min_area, 0.0, 1e3, "m^2")?;
        let Some(g) = gas else {
            return Err(CaseError::new(key, "the analyses need a [gas] section"));
        };
        let zmax = g.origin[2] + g.extent[2];
        check_range(&format!("{key}.fit_start"), self.fit_start, g.origin[2], zmax, "m")?;
        if let Some(z1) = self.fit_end {
            check_range(&format!("{key}.fit_end"), z1, self.fit_start, zmax, "m")?;
        }
        for (k, name) in [("reactant", &self.reactant), ("tracer", &self.tracer)] {
            if let Some(n) = name {
                if !g.species.iter().any(|s| &s.name == n) {
                    return Err(CaseError::new(format!("{key}.{k}"), format!("no species `{n}` in gas.species")));
                }
            }
        }
        Ok(())
    }
}
