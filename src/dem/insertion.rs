//! Continuous insertion and outlets, with an exact count of the solids.
//!
//! **Insertion** ([`Inserter`]): particles of one diameter at a constant mass
//! rate `m_dot` (kg/s). A fractional accumulator `a += m_dot dt / m_p` is
//! advanced at every exchange and `floor(a)` particles are inserted (the
//! choice between an accumulator and Poisson draws: the accumulator gives the
//! exact mean rate with no shot noise, so the solids budget of a short run
//! matches the feed to one particle). Each centre is drawn uniformly inside
//! the case's box; a candidate closer than the sum of radii to any particle,
//! or closer than its radius to a wall that acts there, is redrawn, up to
//! `max_attempts` times; a particle that still finds no room is deferred to
//! the next exchange (counted, and warned about once), so a blocked inlet
//! shows up instead of silently lowering the feed. The overlap test is a
//! scan of the particles whose centre lies within one diameter of the box
//! (cost O(N) per exchange, small next to a DEM step).
//! The active/inert label of each new particle is drawn from the case's
//! active fraction with the inserter's own seeded stream.
//!
//! **Outlets** ([`Outlets`]): a mobile particle whose centre lies inside an
//! outlet box is removed and counted by outlet (number and mass). Frozen
//! particles are never removed.
//!
//! The budget [`SolidsBudget`] counts particles, so `initial + inserted =
//! removed + held` holds exactly; masses are summed alongside.

use super::particles::NewParticle;
use super::Dem;
use crate::case::{InsertionSpec, OutletSpec, ParticlesSection};
use crate::closures::contact::Vec3;
use crate::rng::Rng;
use serde::Serialize;

/// The inserter's state.
#[derive(Debug, Clone)]
pub struct Inserter {
    pub spec: InsertionSpec,
    /// Mass of one particle, kg.
    pub particle_mass: f64,
    material: u16,
    density: f64,
    pub(crate) rng: Rng,
    /// Fraction of new particles labelled reactive.
    pub active_fraction: f64,
    /// Particles owed (fractional accumulator).
    pub(crate) owed: f64,
    /// Particles inserted so far.
    pub inserted: u64,
    /// Their mass, kg.
    pub inserted_mass: f64,
    /// Insertions deferred for lack of room (summed over exchanges).
    pub deferred: u64,
    /// Candidate positions rejected for overlap.
    pub rejected: u64,
    /// The first deferral, as a warning.
    pub warning: Option<String>,
}

impl Inserter {
    pub fn new(spec: &InsertionSpec, s: &ParticlesSection, seed: u64) -> Inserter {
        let i = s.materials.iter().position(|m| m.name == spec.material).unwrap_or(0);
        let density = s.materials[i].density;
        let r = 0.5 * spec.diameter;
        Inserter {
            spec: spec.clone(),
            particle_mass: density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
            material: i as u16,
            density,
            rng: Rng::new(seed ^ 0x1125_e47e),
            active_fraction: 1.0,
            owed: 0.0,
            inserted: 0,
            inserted_mass: 0.0,
            deferred: 0,
            rejected: 0,
            warning: None,
        }
    }

    /// Particles per second of the feed.
    pub fn rate(&self) -> f64 {
        self.spec.mass_rate / self.particle_mass
    }

    /// Insert the particles owed after `dt` seconds ending at `time`.
    pub fn insert(&mut self, dem: &mut Dem, time: f64, dt: f64) {
        let t0 = time - dt;
        let on_from = t0.max(self.spec.start);
        let on_to = match self.spec.stop {
            Some(s) => time.min(s),
            None => time,
        };
        if on_to > on_from {
            self.owed += self.rate() * (on_to - on_from);
        }
        let n = self.owed.floor();
        if n < 1.0 {
            return;
        }
        let r = 0.5 * self.spec.diameter;
        let (lo, hi) = (Vec3::from(self.spec.min), Vec3::from(self.spec.max));
        // Particles that could touch a candidate: centre within one diameter
        // (plus the largest radius) of the box.
        let reach = r + dem.particles.max_radius();
        let near: Vec<usize> = (0..dem.particles.len())
            .filter(|&i| {
                let x = dem.particles.x[i];
                (0..3).all(|d| x[d] >= lo[d] - reach && x[d] <= hi[d] + reach)
            })
            .collect();
        let mut placed: Vec<Vec3> = Vec::new();
        let mut done = 0u64;
        for _ in 0..n as u64 {
            let mut spot = None;
            for _ in 0..self.spec.max_attempts {
                let x = Vec3::new(
                    self.rng.range(lo[0], hi[0].max(lo[0])),
                    self.rng.range(lo[1], hi[1].max(lo[1])),
                    self.rng.range(lo[2], hi[2].max(lo[2])),
                );
                let p = &dem.particles;
                let free = near.iter().all(|&j| (p.x[j] - x).norm() >= p.radius[j] + r)
                    && placed.iter().all(|q| (q - x).norm() >= 2.0 * r)
                    && dem.walls.iter().all(|w| !w.covers(&x) || w.distance(&x) >= r);
                if free {
                    spot = Some(x);
                    break;
                }
                self.rejected += 1;
            }
            let Some(x) = spot else { break };
            placed.push(x);
            let active = self.rng.uniform() < self.active_fraction;
            dem.add_particle(NewParticle {
                x,
                v: Vec3::from(self.spec.velocity),
                w: Vec3::zeros(),
                radius: r,
                density: self.density,
                material: self.material,
                frozen: false,
                active,
                id: None,
            });
            done += 1;
        }
        self.owed -= done as f64;
        self.inserted += done;
        self.inserted_mass += done as f64 * self.particle_mass;
        if done < n as u64 {
            self.deferred += n as u64 - done;
            if self.warning.is_none() {
                let m = format!(
                    "warning: insertion at t = {time:.6e} s found no free position for {} particle(s) in {} draws each; they are deferred (the insertion box is crowded: enlarge it or lower the rate)",
                    n as u64 - done,
                    self.spec.max_attempts
                );
                eprintln!("{m}");
                self.warning = Some(m);
            }
        }
    }
}

/// The outlets and their counts.
#[derive(Debug, Clone, Default)]
pub struct Outlets {
    pub specs: Vec<OutletSpec>,
    /// Particles removed per outlet.
    pub removed: Vec<u64>,
    /// Mass removed per outlet, kg.
    pub removed_mass: Vec<f64>,
    /// Mass removed at the last exchange (all outlets), kg.
    pub last_mass: f64,
}

impl Outlets {
    pub fn new(specs: &[OutletSpec]) -> Outlets {
        Outlets {
            specs: specs.to_vec(),
            removed: vec![0; specs.len()],
            removed_mass: vec![0.0; specs.len()],
            last_mass: 0.0,
        }
    }

    /// Remove the mobile particles inside an outlet box.
    pub fn remove(&mut self, dem: &mut Dem) {
        self.last_mass = 0.0;
        if self.specs.is_empty() {
            return;
        }
        let mut i = dem.particles.len();
        while i > 0 {
            i -= 1;
            let p = &dem.particles;
            if p.is_frozen(i) {
                continue;
            }
            let x = p.x[i];
            if let Some(o) = self.specs.iter().position(|o| (0..3).all(|d| x[d] >= o.min[d] && x[d] <= o.max[d])) {
                self.removed[o] += 1;
                self.removed_mass[o] += p.mass[i];
                self.last_mass += p.mass[i];
                dem.remove_particle(i);
            }
        }
    }
}

/// The solids count of a run: `initial + inserted = removed + held` exactly.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SolidsBudget {
    /// Mobile particles at the start.
    pub initial: u64,
    pub inserted: u64,
    /// Per outlet: name and particles removed.
    pub removed: Vec<(String, u64)>,
    /// Mobile particles now.
    pub held: u64,
    /// Insertions deferred for lack of room.
    pub deferred: u64,
    /// kg
    pub initial_mass: f64,
    /// kg
    pub inserted_mass: f64,
    /// kg
    pub removed_mass: f64,
    /// kg
    pub held_mass: f64,
    /// `initial + inserted - removed - held` (particles): zero.
    pub imbalance: i64,
}
