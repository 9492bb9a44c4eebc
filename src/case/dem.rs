//! The `[particles]` section: the DEM part of a case.

use super::{check_positive, check_range, CaseError};
use serde::Deserialize;
use std::path::Path;

/// A 3-vector in a case file, `[x, y, z]`.
pub type V3 = [f64; 3];

/// The DEM part of a case.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    /// DEM time step, s.
    pub dt: f64,
    /// Gravitational acceleration, m/s^2.
    #[serde(default)]
    pub gravity: V3,
    /// Neighbour-list skin as a fraction of the largest particle diameter.
    /// The list is rebuilt when a particle has moved more than half the skin.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Steps between spatial re-sorts of the particle arrays (0: never).
    /// Results do not depend on it (the force sums run in particle-id order).
    #[serde(default = "default_sort_interval")]
    pub sort_interval: u64,
    /// Largest overlap allowed during a run, as a fraction of the smaller
    /// radius; beyond it the run stops with an error (runaway overlap).
    #[serde(default = "default_max_overlap")]
    pub max_overlap: f64,
    /// How contacts are integrated in time: `windowed` (default) or
    /// `classic` (LIGGGHTS's scheme); see `dem::integrate`.
    #[serde(default)]
    pub contact_integration: ContactIntegration,
    /// Step-consistent normal damping (see `dem::calibration`): the linear
    /// law's `eta_n` scaled so that a lone contact at this `dt` rebounds,
    /// averaged over start phases, with the input `e_n` (the continuous
    /// coefficient loses 3.6 % of `e_n = 0.5` at `t_c/10`). Default: on for
    /// linear laws under the `windowed` integration; `true` is refused with
    /// `classic` (LIGGGHTS's scheme, kept as it is) and ignored for a Hertz law.
    #[serde(default)]
    pub calibrate_damping: Option<bool>,
    /// Overlap tolerated in the initial state, as a fraction of the smaller
    /// radius (default 1e-9: none). A settled bed read from a file has small
    /// contact overlaps; give their size here (e.g. 0.01) to accept it.
    #[serde(default = "default_initial_overlap")]
    pub initial_overlap: f64,
    /// Particle–particle contact law.
    pub contact: ContactSpec,
    /// Particle–wall contact law (defaults to the particle–particle one).
    pub wall_contact: Option<ContactSpec>,
    /// Materials; particles refer to them by name. Default: one "glass", 2500 kg/m^3.
    #[serde(default = "default_materials")]
    pub materials: Vec<MaterialSpec>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Initial particles, from any number of sources.
    #[serde(default)]
    pub init: Vec<InitSpec>,
    /// Continuous insertion at a mass rate (a riser's solids feed).
    #[serde(default)]
    pub insertion: Option<InsertionSpec>,
    /// Boxes that remove the mobile particles whose centre enters them
    /// (a riser's outlet), each counted by name.
    #[serde(default)]
    pub outlets: Vec<OutletSpec>,
}

/// Continuous insertion: particles of one size at a constant mass rate,
/// at uniformly drawn positions inside a box of centres, each candidate
/// that overlaps a particle or a wall redrawn (see `dem::insertion`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsertionSpec {
    /// Mass rate, kg/s (a riser: solids flux G_s times the cross-section).
    pub mass_rate: f64,
    /// Low corner of the box the centres are drawn in, m.
    pub min: V3,
    /// High corner of the box the centres are drawn in, m.
    pub max: V3,
    /// Diameter, m.
    pub diameter: f64,
    #[serde(default = "default_material_name")]
    pub material: String,
    /// Initial velocity, m/s.
    #[serde(default)]
    pub velocity: V3,
    /// Time insertion starts, s.
    #[serde(default)]
    pub start: f64,
    /// Time insertion stops, s (absent: never).
    #[serde(default)]
    pub stop: Option<f64>,
    /// Draws per particle before it is deferred to the next insertion.
    #[serde(default = "default_attempts")]
    pub max_attempts: usize,
}

fn default_attempts() -> usize {
    100
}

/// An outlet: mobile particles whose centre lies inside the box are removed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutletSpec {
    pub name: String,
    /// Low corner, m.
    pub min: V3,
    /// High corner, m.
    pub max: V3,
}

/// A circle in the x–z plane, m.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleXz {
    /// Centre `[x, z]`, m.
    pub centre: [f64; 2],
    /// Radius, m.
    pub radius: f64,
}

fn default_skin() -> f64 {
    0.1
}
fn default_sort_interval() -> u64 {
    1000
}
fn default_initial_overlap() -> f64 {
    1e-9
}
fn default_max_overlap() -> f64 {
    0.2
}
fn default_materials() -> Vec<MaterialSpec> {
    vec![MaterialSpec {
        name: "glass".into(),
        density: 2500.0,
    }]
}

/// The time integration of contacts.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ContactIntegration {
    /// Predicted full-step velocity in the damping, impulse-window weighting
    /// of contacts that start or end inside a step.
    #[default]
    Windowed,
    /// Half-step velocity in the damping, no window (as LIGGGHTS 3.8).
    Classic,
}

/// A particle material.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    /// Density, kg/m^3.
    pub density: f64,
}

/// A contact law and its parameters. Unknown model names fail at parse time
/// with the list of valid ones.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ContactSpec {
    /// Linear spring–dashpot with Coulomb friction (Cundall & Strack; the
    /// Deen et al. 2007 form of MODEL.md section 6).
    LinearSpringDashpot {
        /// Normal stiffness, N/m.
        k_n: f64,
        /// Normal restitution coefficient, (0, 1].
        e_n: f64,
        /// Tangential restitution coefficient (sticking regime), (0, 1].
        e_t: f64,
        /// Coulomb friction coefficient.
        mu: f64,
    },
    /// Hertz–Mindlin (no-slip) with restitution-based damping, the
    /// formulation of LIGGGHTS's `model hertz`.
    HertzMindlin {
        /// Young's modulus, Pa.
        youngs_modulus: f64,
        /// Poisson ratio.
        poisson_ratio: f64,
        /// Normal restitution coefficient, (0, 1].
        e_n: f64,
        /// Coulomb friction coefficient.
        mu: f64,
        /// Impact speed used to estimate the contact time for the step guard, m/s.
        #[serde(default = "default_char_velocity")]
        characteristic_velocity: f64,
    },
}

fn default_char_velocity() -> f64 {
    1.0
}

impl ContactSpec {
    fn validate(&self, key: &str) -> Result<(), CaseError> {
        match *self {
            ContactSpec::LinearSpringDashpot { k_n, e_n, e_t, mu } => {
                check_range(&format!("{key}.k_n"), k_n, 1e-6, 1e12, "N/m")?;
                restitution(&format!("{key}.e_n"), e_n)?;
                restitution(&format!("{key}.e_t"), e_t)?;
                check_range(&format!("{key}.mu"), mu, 0.0, 10.0, "")?;
            }
            ContactSpec::HertzMindlin {
                youngs_modulus,
                poisson_ratio,
                e_n,
                mu,
                characteristic_velocity,
            } => {
                check_range(&format!("{key}.youngs_modulus"), youngs_modulus, 1e3, 1e13, "Pa")?;
                check_range(&format!("{key}.poisson_ratio"), poisson_ratio, -0.99, 0.4999, "")?;
                restitution(&format!("{key}.e_n"), e_n)?;
                check_range(&format!("{key}.mu"), mu, 0.0, 10.0, "")?;
                check_range(&format!("{key}.characteristic_velocity"), characteristic_velocity, 1e-6, 1e3, "m/s")?;
            }
        }
        Ok(())
    }
}

fn restitution(key: &str, e: f64) -> Result<(), CaseError> {
    if !(e.is_finite() && e > 0.0 && e <= 1.0) {
        return Err(CaseError::new(
            key,
            format!("a restitution coefficient must lie in (0, 1], got {e}"),
        ));
    }
    Ok(())
}

/// A wall.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WallSpec {
    /// An infinite plane through `point` with unit `normal` pointing into the
    /// domain. With `extent_min`/`extent_max` (an axis-aligned box, m) the wall
    /// only acts on particles whose centre lies inside that box: a wall with a
    /// hole or a finite patch.
    Plane {
        point: V3,
        normal: V3,
        extent_min: Option<V3>,
        extent_max: Option<V3>,
    },
    /// The inside of an axis-aligned box: six planes, m.
    Box { min: V3, max: V3 },
}

/// A source of initial particles.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitSpec {
    /// Particles listed in the case.
    List {
        #[serde(default = "default_material_name")]
        material: String,
        #[serde(default)]
        frozen: bool,
        particles: Vec<ParticleSpec>,
    },
    /// A CSV file with the header `id,x,y,z[,vx,vy,vz][,wx,wy,wz][,radius]`
    /// (SI), or a LIGGGHTS/LAMMPS text dump (`ITEM: ATOMS id x y z ...`).
    File {
        path: String,
        #[serde(default = "default_material_name")]
        material: String,
        /// Diameter where the file has no radius column, m.
        diameter: Option<f64>,
        #[serde(default)]
        frozen: bool,
    },
    /// A jittered cubic lattice filling a box.
    Lattice {
        min: V3,
        max: V3,
        /// Lattice spacing, m (at least the diameter).
        spacing: f64,
        /// Diameter, m.
        diameter: f64,
        /// Random displacement of each site, as a fraction of (spacing - diameter)/2.
        #[serde(default)]
        jitter: f64,
        /// Stop after this many particles (default: fill the box).
        count: Option<usize>,
        #[serde(default = "default_material_name")]
        material: String,
        #[serde(default)]
        velocity: V3,
        #[serde(default)]
        frozen: bool,
        /// Keep only the sites whose centre `(x, z)` lies at least one radius
        /// outside this circle: with a frozen lattice in the top corner of a
        /// riser, the fixed-particle bend that turns the flow to the outlet.
        #[serde(default)]
        outside_circle: Option<CircleXz>,
        /// Whether these particles can react (default true). A fixed bend is
        /// usually inert; the case's `coupling.active_fraction` draw applies
        /// only to reactive particles.
        #[serde(default = "super::yes")]
        reactive: bool,
    },
}

fn default_material_name() -> String {
    "glass".into()
}

/// One listed particle.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Position of the centre, m.
    pub x: V3,
    /// Velocity, m/s.
    #[serde(default)]
    pub v: V3,
    /// Angular velocity, rad/s.
    #[serde(default)]
    pub w: V3,
    /// Diameter, m.
    pub d: f64,
}

fn check_vec(key: &str, v: &V3) -> Result<(), CaseError> {
    if v.iter().any(|c| !c.is_finite()) {
        return Err(CaseError::new(key, format!("components must be finite, got {v:?}")));
    }
    Ok(())
}

/// Diameters accepted, m: from 1 µm to 0.5 m (a diameter of 850 where metres
/// are meant is caught).
pub const DIAMETER_RANGE: (f64, f64) = (1e-6, 0.5);

impl ParticlesSection {
    pub(crate) fn validate(&self, key: &str, base: &Path) -> Result<(), CaseError> {
        check_positive(&format!("{key}.dt"), self.dt, "s")?;
        if self.calibrate_damping == Some(true) && self.contact_integration == ContactIntegration::Classic {
            return Err(CaseError::new(
                format!("{key}.calibrate_damping"),
                "the step calibration of the damping belongs to the windowed integration; `classic` reproduces LIGGGHTS's scheme unchanged",
            ));
        }
        check_range(&format!("{key}.dt"), self.dt, 1e-12, 1.0, "s")?;
        check_vec(&format!("{key}.gravity"), &self.gravity)?;
        check_range(&format!("{key}.skin"), self.skin, 0.0, 2.0, "diameters")?;
        check_range(&format!("{key}.max_overlap"), self.max_overlap, 1e-6, 1.0, "radii")?;
        check_range(&format!("{key}.initial_overlap"), self.initial_overlap, 0.0, 0.1, "radii")?;
        self.contact.validate(&format!("{key}.contact"))?;
        if let Some(w) = &self.wall_contact {
            w.validate(&format!("{key}.wall_contact"))?;
            if std::mem::discriminant(w) != std::mem::discriminant(&self.contact) {
                return Err(CaseError::new(
                    format!("{key}.wall_contact.model"),
                    "the wall contact law must be the same model as the particle contact law",
                ));
            }
        }
        if self.materials.is_empty() {
            return Err(CaseError::new(format!("{key}.materials"), "at least one material is needed"));
        }
        for (i, m) in self.materials.iter().enumerate() {
            check_range(&format!("{key}.materials[{i}].density"), m.density, 1.0, 1e5, "kg/m^3")?;
            if self.materials[..i].iter().any(|o| o.name == m.name) {
                return Err(CaseError::new(
                    format!("{key}.materials[{i}].name"),
                    format!("duplicate material {:?}", m.name),
                ));
            }
        }
        let material_known = |k: &str, name: &str| -> Result<(), CaseError> {
            if self.materials.iter().any(|m| m.name == name) {
                Ok(())
            } else {
                Err(CaseError::new(
                    k,
                    format!(
                        "unknown material {name:?}; defined: {}",
                        self.materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                ))
            }
        };
        for (i, w) in self.walls.iter().enumerate() {
            let k = format!("{key}.walls[{i}]");
            match w {
                WallSpec::Plane {
                    point,
                    normal,
                    extent_min,
                    extent_max,
                } => {
                    check_vec(&format!("{k}.point"), point)?;
                    check_vec(&format!("{k}.normal"), normal)?;
                    let n2: f64 = normal.iter().map(|c| c * c).sum();
                    if n2 < 1e-24 {
                        return Err(CaseError::new(format!("{k}.normal"), "the normal must not be zero"));
                    }
                    if extent_min.is_some() != extent_max.is_some() {
                        return Err(CaseError::new(
                            format!("{k}.extent_min"),
                            "give both extent_min and extent_max, or neither",
                        ));
                    }
                    if let (Some(a), Some(b)) = (extent_min, extent_max) {
                        if (0..3).any(|d| a[d] > b[d]) {
                            return Err(CaseError::new(
                                format!("{k}.extent_max"),
                                "must be >= extent_min in every component",
                            ));
                        }
                    }
                }
                WallSpec::Box { min, max } => {
                    check_vec(&format!("{k}.min"), min)?;
                    check_vec(&format!("{k}.max"), max)?;
                    if (0..3).any(|d| min[d] >= max[d]) {
                        return Err(CaseError::new(format!("{k}.max"), "must exceed min in every component"));
                    }
                }
            }
        }
        for (i, s) in self.init.iter().enumerate() {
            let k = format!("{key}.init[{i}]");
            match s {
                InitSpec::List { material, particles, .. } => {
                    material_known(&format!("{k}.material"), material)?;
                    for (j, p) in particles.iter().enumerate() {
                        let kp = format!("{k}.particles[{j}]");
                        check_vec(&format!("{kp}.x"), &p.x)?;
                        check_vec(&format!("{kp}.v"), &p.v)?;
                        check_vec(&format!("{kp}.w"), &p.w)?;
                        check_range(&format!("{kp}.d"), p.d, DIAMETER_RANGE.0, DIAMETER_RANGE.1, "m")?;
                    }
                }
                InitSpec::File {
                    path, material, diameter, ..
                } => {
                    material_known(&format!("{k}.material"), material)?;
                    if let Some(d) = diameter {
                        check_range(&format!("{k}.diameter"), *d, DIAMETER_RANGE.0, DIAMETER_RANGE.1, "m")?;
                    }
                    let p = base.join(path);
                    if !p.is_file() {
                        return Err(CaseError::new(format!("{k}.path"), format!("file {} not found", p.display())));
                    }
                }
                InitSpec::Lattice {
                    min,
                    max,
                    spacing,
                    diameter,
                    jitter,
                    material,
                    velocity,
                    outside_circle,
                    ..
                } => {
                    material_known(&format!("{k}.material"), material)?;
                    check_vec(&format!("{k}.min"), min)?;
                    check_vec(&format!("{k}.max"), max)?;
                    check_vec(&format!("{k}.velocity"), velocity)?;
                    check_range(&format!("{k}.diameter"), *diameter, DIAMETER_RANGE.0, DIAMETER_RANGE.1, "m")?;
                    check_range(&format!("{k}.spacing"), *spacing, *diameter, 1e3 * diameter, "m")?;
                    check_range(&format!("{k}.jitter"), *jitter, 0.0, 1.0, "")?;
                    if (0..3).any(|d| min[d] >= max[d]) {
                        return Err(CaseError::new(format!("{k}.max"), "must exceed min in every component"));
                    }
                    if let Some(c) = outside_circle {
                        check_positive(&format!("{k}.outside_circle.radius"), c.radius, "m")?;
                        if c.centre.iter().any(|v| !v.is_finite()) {
                            return Err(CaseError::new(format!("{k}.outside_circle.centre"), "components must be finite"));
                        }
                    }
                    let n: f64 = (0..3).map(|d| ((max[d] - min[d]) / spacing).floor().max(0.0) + 1.0).product();
                    if n > 5e7 {
                        return Err(CaseError::new(
                            format!("{k}.spacing"),
                            format!("the lattice would hold {n:e} particles (limit 5e7)"),
                        ));
                    }
                }
            }
        }
        if let Some(ins) = &self.insertion {
            let k = format!("{key}.insertion");
            check_positive(&format!("{k}.mass_rate"), ins.mass_rate, "kg/s")?;
            check_range(&format!("{k}.mass_rate"), ins.mass_rate, 0.0, 1e4, "kg/s")?;
            check_vec(&format!("{k}.min"), &ins.min)?;
            check_vec(&format!("{k}.max"), &ins.max)?;
            check_vec(&format!("{k}.velocity"), &ins.velocity)?;
            if (0..3).any(|d| ins.min[d] > ins.max[d]) {
                return Err(CaseError::new(format!("{k}.max"), "must be >= min in every component"));
            }
            check_range(&format!("{k}.diameter"), ins.diameter, DIAMETER_RANGE.0, DIAMETER_RANGE.1, "m")?;
            material_known(&format!("{k}.material"), &ins.material)?;
            check_range(&format!("{k}.start"), ins.start, 0.0, 1e4, "s")?;
            if let Some(t) = ins.stop {
                check_range(&format!("{k}.stop"), t, ins.start, 1e4, "s")?;
            }
            check_range(&format!("{k}.max_attempts"), ins.max_attempts as f64, 1.0, 1e6, "")?;
        }
        for (i, o) in self.outlets.iter().enumerate() {
            let k = format!("{key}.outlets[{i}]");
            check_vec(&format!("{k}.min"), &o.min)?;
            check_vec(&format!("{k}.max"), &o.max)?;
            if (0..3).any(|d| o.min[d] >= o.max[d]) {
                return Err(CaseError::new(format!("{k}.max"), "must exceed min in every component"));
            }
            if self.outlets[..i].iter().any(|q| q.name == o.name) {
                return Err(CaseError::new(format!("{k}.name"), format!("duplicate outlet {:?}", o.name)));
            }
        }
        Ok(())
    }
}
