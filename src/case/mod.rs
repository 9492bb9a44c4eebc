//! Case files (TOML) -> validated, typed parameters.
//!
//! This is the only module that knows key names and strings. Parsing is done by
//! serde with `deny_unknown_fields`, so an unknown or missing key is an error
//! that names it; [`Case::validate`] then checks ranges and combinations and
//! names the offending key with its path (`particles.contact.e_n`). No input
//! makes this module panic.
//!
//! A case is composed of optional parts: a scene without `[particles]` has no
//! DEM, a scene without `[gas]` has no grid.

use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

pub mod analysis;
pub mod coupling;
pub mod dem;
pub mod gas;

pub use analysis::AnalysisSection;
pub use coupling::CouplingSection;
pub use dem::*;
pub use gas::GasSection;

/// A case-file error: the key (a dotted path) and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseError {
    /// Dotted path of the offending key, or `(file)` / `(parse)`.
    pub key: String,
    pub message: String,
}

impl fmt::Display for CaseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.key, self.message)
    }
}

impl std::error::Error for CaseError {}

impl CaseError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// Check `lo <= value <= hi` (and finite); `unit` is printed in the message.
pub fn check_range(key: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<(), CaseError> {
    if !value.is_finite() {
        return Err(CaseError::new(key, format!("must be a finite number, got {value}")));
    }
    if value < lo || value > hi {
        return Err(CaseError::new(
            key,
            format!("{value} {unit} is out of range [{lo:e}, {hi:e}] {unit}"),
        ));
    }
    Ok(())
}

/// A serde default of `true`.
pub(crate) fn yes() -> bool {
    true
}

/// Check `value > 0` and finite.
pub fn check_positive(key: &str, value: f64, unit: &str) -> Result<(), CaseError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(CaseError::new(
            key,
            format!("must be a positive finite number ({unit}), got {value}"),
        ));
    }
    Ok(())
}

/// The `[simulation]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Case name, used in outputs.
    #[serde(default = "default_name")]
    pub name: String,
    /// Simulated time to run, s.
    pub duration: f64,
    /// Seed of the case's random generator (insertion, labels).
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_name() -> String {
    "case".into()
}
fn default_seed() -> u64 {
    1
}

/// The `[output]` section.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Interval of the time series of diagnostics (kinetic energy, counts), s.
    /// Zero or absent: 100 samples over the run.
    #[serde(default)]
    pub series_interval: f64,
    /// Write the final particles as CSV (`particles_final.csv`).
    #[serde(default)]
    pub final_particles: bool,
    /// Interval of the ParaView snapshots in `OUT/vtk/` (gas `.vti`,
    /// particles `.vtp`, one `.pvd` collection each), s. Snapshots are taken
    /// at the first series sample at or after each multiple. Zero or absent:
    /// only the initial and final state.
    #[serde(default)]
    pub vtk_interval: f64,
    /// Interval of the checkpoints (`OUT/checkpoint.bin`, overwritten
    /// atomically; `cfddem resume OUT` continues from it), s, taken at the
    /// first series sample at or after each multiple. Zero or absent: only
    /// the final checkpoint.
    #[serde(default)]
    pub checkpoint_interval: f64,
}

/// A whole case file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub simulation: SimulationSection,
    /// The DEM part; absent for a scene without particles.
    pub particles: Option<ParticlesSection>,
    /// The gas part; absent for a scene without gas.
    pub gas: Option<GasSection>,
    /// The particle–gas coupling; required when both parts are present.
    pub coupling: Option<CouplingSection>,
    /// Sampling and post-processing (the riser analyses).
    pub analysis: Option<AnalysisSection>,
    #[serde(default)]
    pub output: OutputSection,
    /// The folder the case file is in: relative paths in the case resolve here.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The case file's text (kept for checkpoints).
    #[serde(skip)]
    pub source: String,
}

impl Case {
    /// Parse a case from TOML text. `base_dir` resolves relative file paths.
    pub fn from_toml(text: &str, base_dir: &Path) -> Result<Case, CaseError> {
        let mut case: Case = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let key = key_from_toml_message(&msg);
            let loc = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            CaseError::new(key, format!("{msg}{loc}"))
        })?;
        case.base_dir = base_dir.to_path_buf();
        case.source = text.to_string();
        case.validate()?;
        Ok(case)
    }

    /// Read and parse a case file.
    pub fn from_file(path: &Path) -> Result<Case, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|e| CaseError::new("(file)", format!("cannot read {}: {e}", path.display())))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Case::from_toml(&text, &base)
    }

    /// Replace the simulated duration (s), as `cfddem run --duration` and
    /// `cfddem resume --duration` do, and check the case again with it; on
    /// an error (which names `flag`) the case keeps its duration.
    pub fn set_duration(&mut self, t: f64, flag: &str) -> Result<(), CaseError> {
        if !(t.is_finite() && t > 0.0) {
            return Err(CaseError::new(flag, format!("must be a positive number of seconds, got {t}")));
        }
        let old = self.simulation.duration;
        self.simulation.duration = t;
        if let Err(e) = self.validate() {
            self.simulation.duration = old;
            return Err(CaseError::new(flag, format!("{t} s does not fit the case: {e}")));
        }
        Ok(())
    }

    /// Range and consistency checks, naming the key.
    pub fn validate(&self) -> Result<(), CaseError> {
        check_range("simulation.duration", self.simulation.duration, 0.0, 1e4, "s")?;
        if self.simulation.duration <= 0.0 {
            return Err(CaseError::new("simulation.duration", "must be positive (s)"));
        }
        if self.output.series_interval < 0.0 || !self.output.series_interval.is_finite() {
            return Err(CaseError::new(
                "output.series_interval",
                "must be zero or a positive number of seconds",
            ));
        }
        if self.output.checkpoint_interval < 0.0 || !self.output.checkpoint_interval.is_finite() {
            return Err(CaseError::new(
                "output.checkpoint_interval",
                "must be zero or a positive number of seconds",
            ));
        }
        if self.output.vtk_interval < 0.0 || !self.output.vtk_interval.is_finite() {
            return Err(CaseError::new(
                "output.vtk_interval",
                "must be zero or a positive number of seconds",
            ));
        }
        if self.particles.is_none() && self.gas.is_none() {
            return Err(CaseError::new(
                "(case)",
                "the case has no part to run: add a [particles] or a [gas] section",
            ));
        }
        match (&self.particles, &self.gas, &self.coupling) {
            (Some(_), Some(_), None) => {
                return Err(CaseError::new(
                    "coupling",
                    "a case with both [particles] and [gas] needs a [coupling] section (drag, sub_steps, ...)",
                ))
            }
            (p, g, Some(_)) if p.is_none() || g.is_none() => {
                return Err(CaseError::new("coupling", "a [coupling] section needs both [particles] and [gas]"))
            }
            _ => {}
        }
        if let Some(p) = &self.particles {
            p.validate("particles", &self.base_dir)?;
        }
        if let Some(g) = &self.gas {
            g.validate("gas")?;
        }
        if let (Some(c), Some(p), Some(g)) = (&self.coupling, &self.particles, &self.gas) {
            c.validate("coupling", p, g)?;
        }
        if let Some(a) = &self.analysis {
            a.validate("analysis", self.gas.as_ref())?;
        }
        Ok(())
    }
}

/// Pull the field name out of serde's "unknown field `x`" / "missing field `x`".
fn key_from_toml_message(msg: &str) -> String {
    for pat in ["unknown field `", "missing field `", "unknown variant `"] {
        if let Some(i) = msg.find(pat) {
            let rest = &msg[i + pat.len()..];
            if let Some(j) = rest.find('`') {
                return rest[..j].to_string();
            }
        }
    }
    "(parse)".into()
}
