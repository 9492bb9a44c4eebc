//! The `[coupling]` section: how particles and gas exchange momentum and
//! species (MODEL.md sections 2–5, 7).
//!
//! ```toml
//! [coupling]
//! drag = { model = "beetstra2007" }        # see closures::drag::DragModel
//! mass_transfer = { model = "gunn1978" }   # see closures::mass_transfer::MassTransferModel
//! method = "kernel"                        # "kernel" (Deen et al. 2004) | "centroid"
//! kernel_half_width = 1.5                  # particle diameters
//! sub_steps = 10                           # DEM steps per gas step: particles.dt * sub_steps = gas.dt
//! voidage_floor = 0.3                      # the gas never sees a voidage below this
//! active_fraction = 1.0                    # fraction of reactive particles, drawn once
//! budgets = false                          # exchange budgets every step
//! particle_drag = "explicit"               # "explicit" | "semi_implicit" (see coupling)
//! self_induced_correction = false          # dilute flows: drag on the undisturbed slip (coupling::self_induced)
//! wall_interpolation = "mirror"            # "mirror" | "linear_to_wall" (see WallInterpolation)
//! [[coupling.reactions]]
//! species = "reactant"
//! k_r = 100.0                              # 1/s, per unit particle volume, active particles only
//! ```

use super::{check_range, CaseError, GasSection, ParticlesSection};
use crate::closures::drag::DragModel;
use crate::closures::mass_transfer::MassTransferModel;
use serde::Deserialize;

/// Mapping method, as a case file names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MethodSpec {
    #[default]
    Kernel,
    Centroid,
}

/// How the particle side of the drag is integrated over the DEM sub-steps
/// (see [`crate::coupling`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ParticleDragSpec {
    /// `K_p (u^{n+1}(r_p) - v_p^n)` held fixed over the sub-steps; needs
    /// `m_p / K_p > gas.dt`.
    #[default]
    Explicit,
    /// `K_p (u^{n+1}(r_p) - v_p)` integrated exactly in the particle
    /// velocity in every DEM kick; no limit on `K_p gas.dt / m_p`.
    SemiImplicit,
}

/// How the gas velocity interpolated to a particle treats a no-slip wall
/// (MODEL.md section 5 leaves the wall treatment to choose).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WallInterpolation {
    /// The kernel's part beyond the wall mirrored back inside, for
    /// interpolation as for deposition: a particle next to a wall sees the
    /// wall cells' velocities (the default, the conservative pairing with
    /// deposition).
    #[default]
    Mirror,
    /// As `mirror`, then each velocity component tangential to a no-slip
    /// wall face scaled by `min(1, s / (h / 2))`, `s` the particle centre's
    /// distance to that face and `h` the cell size normal to it: the
    /// velocity falls linearly from the wall cell's value at its centre to
    /// zero at the wall, as an interpolation from wall nodes that carry the
    /// wall's zero does (OpenFOAM's `cellPoint`). Not exactly
    /// conservative within that half cell: the particle feels `K (f u - v)`
    /// with the scaled velocity, while the gas's semi-implicit drag acts on
    /// its own face velocities with the same weights, `K (u - v)`; the
    /// difference `K (1 - f) u` (tangential) goes to neither phase, and the
    /// exchange budgets (`coupling.budgets`) show it. For comparisons with
    /// such codes (reference/openfoam/README.md, the riser cross-check), not
    /// the default.
    LinearToWall,
}

/// A first-order surface reaction of one gas species.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionSpec {
    /// The gas species consumed.
    pub species: String,
    /// Rate constant per unit particle volume, 1/s (0: an inert tracer).
    pub k_r: f64,
}

/// The coupling part of a case.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSection {
    #[serde(default)]
    pub drag: DragModel,
    #[serde(default)]
    pub mass_transfer: MassTransferModel,
    #[serde(default)]
    pub method: MethodSpec,
    /// Kernel half-width, particle diameters.
    #[serde(default = "default_half_width")]
    pub kernel_half_width: f64,
    /// DEM sub-steps per gas step.
    pub sub_steps: usize,
    /// Smallest voidage the gas sees.
    #[serde(default = "default_floor")]
    pub voidage_floor: f64,
    /// Fraction of particles that react; the label is drawn once per particle.
    #[serde(default = "default_active")]
    pub active_fraction: f64,
    /// Exchange budgets every step.
    #[serde(default)]
    pub budgets: bool,
    #[serde(default)]
    pub reactions: Vec<ReactionSpec>,
    /// Particle side of the drag.
    #[serde(default)]
    pub particle_drag: ParticleDragSpec,
    /// Estimate and remove the particle's self-induced gas velocity from the
    /// slip its drag sees ([`crate::coupling::self_induced`]): for dilute
    /// flows and single-sphere drag; off by default.
    #[serde(default)]
    pub self_induced_correction: bool,
    /// The gas velocity at a particle next to a no-slip wall.
    #[serde(default)]
    pub wall_interpolation: WallInterpolation,
}

fn default_half_width() -> f64 {
    1.5
}
fn default_floor() -> f64 {
    0.2
}
fn default_active() -> f64 {
    1.0
}

impl CouplingSection {
    /// Range and consistency checks against the other two parts.
    pub fn validate(&self, key: &str, particles: &ParticlesSection, gas: &GasSection) -> Result<(), CaseError> {
        if self.sub_steps == 0 || self.sub_steps > 100_000 {
            return Err(CaseError::new(format!("{key}.sub_steps"), "must be in 1..=100000"));
        }
        let ratio = gas.dt / particles.dt;
        if (ratio - self.sub_steps as f64).abs() > 1e-9 * ratio {
            return Err(CaseError::new(
                format!("{key}.sub_steps"),
                format!(
                    "gas.dt / particles.dt = {} / {} = {ratio} must equal sub_steps = {}",
                    gas.dt, particles.dt, self.sub_steps
                ),
            ));
        }
        if particles.gravity != gas.gravity {
            return Err(CaseError::new(
                "particles.gravity",
                format!(
                    "must equal gas.gravity in a coupled case ({:?} vs {:?} m/s^2)",
                    particles.gravity, gas.gravity
                ),
            ));
        }
        check_range(&format!("{key}.kernel_half_width"), self.kernel_half_width, 0.1, 20.0, "diameters")?;
        let min = crate::coupling::kernel::MIN_HALF_WIDTH_DIAMETERS;
        if self.method == MethodSpec::Kernel && self.kernel_half_width < min {
            return Err(CaseError::new(
                format!("{key}.kernel_half_width"),
                format!(
                    "{} diameters is below the limit {min} (= 15/24): narrower, the kernel's voidage changes with the particle position faster (15/(16 a) per m) than the particle's own volume fraction in a cell can (3/(2 d)), and the voidage spikes as particles cross cells",
                    self.kernel_half_width
                ),
            ));
        }
        check_range(&format!("{key}.voidage_floor"), self.voidage_floor, 1e-3, 0.99, "")?;
        check_range(&format!("{key}.active_fraction"), self.active_fraction, 0.0, 1.0, "")?;
        let mut seen = std::collections::BTreeSet::new();
        for (i, r) in self.reactions.iter().enumerate() {
            let k = format!("{key}.reactions[{i}]");
            if !gas.species.iter().any(|s| s.name == r.species) {
                return Err(CaseError::new(
                    format!("{k}.species"),
                    format!(
                        "no species `{}` in gas.species (defined: {})",
                        r.species,
                        gas.species.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                ));
            }
            if !seen.insert(r.species.as_str()) {
                return Err(CaseError::new(
                    format!("{k}.species"),
                    format!("species `{}` has two reactions", r.species),
                ));
            }
            check_range(&format!("{k}.k_r"), r.k_r, 0.0, 1e9, "1/s")?;
        }
        Ok(())
    }

    /// `k_r` per gas species (in `gas.species` order), 1/s.
    pub fn k_r(&self, gas: &GasSection) -> Vec<f64> {
        gas.species
            .iter()
            .map(|s| self.reactions.iter().find(|r| r.species == s.name).map(|r| r.k_r).unwrap_or(0.0))
            .collect()
    }
}
