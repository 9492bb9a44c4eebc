//! The discrete element method: soft-sphere particles, their contacts with
//! each other and with walls, and their integration in time.
//!
//! One DEM step ([`Dem::step`]) runs these stages, each with a timer:
//! 1. `integration`: half kick and drift ([`integrate::kick_drift`]);
//! 2. `neighbour`: re-sort and rebuild the Verlet list when needed
//!    ([`neighbor`]), and lay the wall springs out for it ([`wall_springs`]);
//! 3. `contacts`: body forces, pair forces, gather, wall forces ([`contacts`]);
//! 4. `integration`: second half kick;
//! 5. guards: non-finite state and runaway overlap stop the run with an error.

pub mod calibration;
pub mod contacts;
pub mod init;
pub mod insertion;
pub mod integrate;
pub mod neighbor;
pub mod particles;
pub mod wall_springs;
pub mod walls;

use crate::case::{CaseError, ContactSpec, ParticlesSection};
use crate::closures::contact::{CalibratedLinear, ContactLaw, HertzMindlin, LinearSpringDashpot, Vec3};
use crate::timers::StageTimers;
use contacts::ContactStats;
use neighbor::{CellGrid, PairList};
use particles::{permute_in_place, Particles};
use walls::Wall;

/// A contact law chosen by the case.
#[derive(Debug, Clone, Copy)]
pub enum Law {
    Linear(LinearSpringDashpot),
    /// The linear law with its damping calibrated to the step (`calibration`).
    CalibratedLinear(CalibratedLinear),
    Hertz(HertzMindlin),
}

/// `$body` with `$l` bound to the law inside `$law` (a `&Law`), one
/// monomorphised kernel per law type.
macro_rules! with_law {
    ($law:expr, |$l:ident| $body:expr) => {
        match $law {
            Law::Linear($l) => $body,
            Law::CalibratedLinear($l) => $body,
            Law::Hertz($l) => $body,
        }
    };
}

impl Law {
    pub fn from_spec(s: &ContactSpec) -> Law {
        match *s {
            ContactSpec::LinearSpringDashpot { k_n, e_n, e_t, mu } => Law::Linear(LinearSpringDashpot::new(k_n, e_n, e_t, mu)),
            ContactSpec::HertzMindlin {
                youngs_modulus,
                poisson_ratio,
                e_n,
                mu,
                ..
            } => Law::Hertz(HertzMindlin::new(youngs_modulus, poisson_ratio, e_n, mu)),
        }
    }

    /// The step calibration's factor on the normal damping of the case's
    /// lightest contact; `None` for an uncalibrated law.
    pub fn damping_factor(&self) -> Option<f64> {
        match self {
            Law::CalibratedLinear(c) => Some(c.c_n_fast / c.law.c_n),
            _ => None,
        }
    }

    /// Contact duration, s (see [`ContactLaw::contact_time`]).
    pub fn contact_time(&self, m_eff: f64, r_eff: f64, v: f64) -> f64 {
        with_law!(self, |l| l.contact_time(m_eff, r_eff, v))
    }
}

/// Why a DEM step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum DemError {
    /// Two bodies overlap by more than the allowed fraction of a radius.
    RunawayOverlap {
        time: f64,
        id_a: u64,
        id_b: Option<u64>,
        ratio: f64,
        limit: f64,
    },
    /// A particle's position or velocity is not finite.
    NonFinite { time: f64, id: u64, what: &'static str },
}

impl std::fmt::Display for DemError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DemError::RunawayOverlap {
                time,
                id_a,
                id_b,
                ratio,
                limit,
            } => {
                let other = match id_b {
                    Some(b) => format!("particle {b}"),
                    None => "a wall".into(),
                };
                write!(f, "DEM contacts, t = {time:.6e} s: particle {id_a} overlaps {other} by {ratio:.3} radii (limit {limit}); the time step is too large or the stiffness too low for the impact speeds")
            }
            DemError::NonFinite { time, id, what } => {
                write!(f, "DEM integration, t = {time:.6e} s: particle {id} has a non-finite {what}")
            }
        }
    }
}

impl std::error::Error for DemError {}

/// The drag on one particle, integrated implicitly (exactly) in its velocity
/// in every half kick ([`integrate::drag_kick`]): the coupling's
/// `particle_drag = "semi_implicit"`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImplicitDrag {
    /// `K_p / m_p`, 1/s (0: no drag).
    pub rate: f64,
    /// The gas velocity at the particle, m/s.
    pub u: Vec3,
    /// Drag impulse received since it was set, N s.
    pub impulse: Vec3,
}

/// The gas as one particle saw it at the end of the last gas step, with
/// the fluid forces: the coupling evaluates the next gas step's drag and
/// mass-transfer closures from it ([`crate::coupling`], "Order of a gas
/// step"). The DEM only keeps it with its particle (sorts, insertions,
/// removals).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FluidSample {
    /// Voidage at the particle, -; NaN: not sampled (inserted since).
    pub eps: f64,
    /// Gas velocity at the particle, m/s.
    pub u: Vec3,
}

impl FluidSample {
    /// No sample yet.
    pub const NONE: FluidSample = FluidSample {
        eps: f64::NAN,
        u: Vec3::new(0.0, 0.0, 0.0),
    };

    /// Whether the coupling has sampled the gas for this particle.
    #[inline]
    pub fn is_set(&self) -> bool {
        !self.eps.is_nan()
    }
}

/// What a step reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct DemStepInfo {
    pub pair: ContactStats,
    pub wall: ContactStats,
    pub rebuilt: bool,
}

/// The DEM part of a simulation.
#[derive(Debug, Clone)]
pub struct Dem {
    pub particles: Particles,
    pub walls: Vec<Wall>,
    /// Tangential springs of particle–wall contacts, for the walls each
    /// particle may touch before the next build.
    pub wall_springs: wall_springs::WallSprings,
    pub list: PairList,
    pub pair_law: Law,
    pub wall_law: Law,
    /// Time step, s.
    pub dt: f64,
    /// Gravity, m/s^2.
    pub gravity: Vec3,
    /// Simulated time, s.
    pub time: f64,
    pub steps: u64,
    /// Particles times steps, summed over the steps done (particles come and go).
    pub particle_steps: u64,
    pub sort_interval: u64,
    /// Runaway-overlap limit, radii.
    pub max_overlap: f64,
    /// Extra per-particle force (fluid forces), N; empty when none.
    pub external_force: Vec<Vec3>,
    /// Drag integrated implicitly in the particle velocity (not part of
    /// `external_force`); empty when none.
    pub implicit_drag: Vec<ImplicitDrag>,
    /// The gas at each particle at the end of the last gas step (the
    /// coupling's); empty when uncoupled.
    pub fluid_samples: Vec<FluidSample>,
    pub timers: StageTimers,
    /// Statistics of the last step.
    pub last: DemStepInfo,
    /// Impulse of the walls on the particles summed over the steps since
    /// this DEM was built (not kept in checkpoints), N s: `dt` times each
    /// step's wall-contact force, the change it makes to the leapfrog
    /// momentum `m v + (dt/2) f` (the momentum budgets use it).
    pub wall_impulse: [f64; 3],
    /// Skin as a fraction of the largest diameter.
    skin_fraction: f64,
    /// Impulse-window contact integration (see [`integrate`]).
    pub windowed: bool,
    /// The window's partial-contact branch (on; off is a diagnostic only:
    /// stability/dem_step shows with it that this branch is what lowers the
    /// windowed scheme's limit in an oscillating packing).
    pub partial_window: bool,
    /// Continuous insertion, if the case has one.
    pub inserter: Option<insertion::Inserter>,
    /// Outlets that remove particles.
    pub outlets: insertion::Outlets,
    /// Mobile particles at the start and their mass, kg.
    pub(crate) initial_mobile: (u64, f64),
}

/// Derived quantities a user wants to see before a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DemDerived {
    pub particles: usize,
    /// Particle–particle contact time of the smallest particle pair, s.
    pub contact_time_pp: f64,
    /// Particle–wall contact time of the smallest particle, s.
    pub contact_time_pw: f64,
    /// DEM step over the shorter contact time.
    pub dt_over_tc: f64,
    /// Factor on the normal damping of the lightest particle–particle and
    /// particle–wall contacts from the step calibration (`calibration`;
    /// `None` when the law is not calibrated).
    pub damping_factor_pp: Option<f64>,
    pub damping_factor_pw: Option<f64>,
}

/// The largest `dt / t_c` accepted. Velocity Verlet on one undamped linear
/// contact is stable up to `dt = 2/omega = (2/pi) t_c`; dense packings
/// (several contacts per particle) and damping lower that limit, and accuracy
/// is lost well before it, so cfddem refuses steps above `t_c / 5`.
pub const MAX_DT_OVER_TC: f64 = 0.2;

impl Dem {
    /// Build the DEM part from its case section.
    pub fn from_case(s: &ParticlesSection, base: &std::path::Path, seed: u64) -> Result<Dem, CaseError> {
        let particles = init::build_particles(s, base, seed)?;
        let walls = walls::build_walls(&s.walls);
        let pair_law = Law::from_spec(&s.contact);
        let wall_law = Law::from_spec(s.wall_contact.as_ref().unwrap_or(&s.contact));
        let mut dem = Dem {
            wall_springs: wall_springs::WallSprings::default(),
            particles,
            walls,
            list: PairList::new(0.0),
            pair_law,
            wall_law,
            dt: s.dt,
            gravity: Vec3::from(s.gravity),
            time: 0.0,
            steps: 0,
            particle_steps: 0,
            sort_interval: s.sort_interval,
            max_overlap: s.max_overlap,
            external_force: Vec::new(),
            implicit_drag: Vec::new(),
            fluid_samples: Vec::new(),
            timers: StageTimers::default(),
            last: DemStepInfo::default(),
            skin_fraction: s.skin,
            windowed: s.contact_integration == crate::case::ContactIntegration::Windowed,
            partial_window: true,
            inserter: s.insertion.as_ref().map(|i| insertion::Inserter::new(i, s, seed)),
            outlets: insertion::Outlets::new(&s.outlets),
            initial_mobile: (0, 0.0),
            wall_impulse: [0.0; 3],
        };
        dem.initial_mobile = dem.mobile();
        dem.list.skin = s.skin * 2.0 * dem.particles.max_radius();
        init::check_initial_overlaps(&dem.particles, &dem.walls, s.initial_overlap.max(1e-9))?;
        let derived = dem.derived(s);
        if derived.dt_over_tc > MAX_DT_OVER_TC {
            return Err(CaseError::new(
                "particles.dt",
                format!(
                    "DEM dt = {:e} s is {:.0} % of the contact time t_c = {:e} s; the stable limit cfddem accepts is t_c/5 = {:e} s",
                    s.dt,
                    100.0 * derived.dt_over_tc,
                    derived.contact_time_pp.min(derived.contact_time_pw),
                    MAX_DT_OVER_TC * derived.contact_time_pp.min(derived.contact_time_pw)
                ),
            ));
        }
        if dem.windowed && s.calibrate_damping.unwrap_or(true) {
            // The lightest contacts: two of the lightest particles, and one at
            // a wall, with their effective masses computed as the kernels do
            // (so that the table's shortcut for them hits).
            let (m, _) = dem.lightest();
            let inv = 1.0 / m;
            let wall_spec = s.wall_contact.as_ref().unwrap_or(&s.contact);
            for (law, spec, m_eff, key) in [
                (&mut dem.pair_law, &s.contact, 1.0 / (inv + inv), "particles.contact.e_n"),
                (
                    &mut dem.wall_law,
                    wall_spec,
                    1.0 / inv,
                    if s.wall_contact.is_some() {
                        "particles.wall_contact.e_n"
                    } else {
                        "particles.contact.e_n"
                    },
                ),
            ] {
                if let (Law::Linear(l), ContactSpec::LinearSpringDashpot { e_n, .. }) = (&*law, spec) {
                    let cal = calibration::calibrate(l, *e_n, s.dt, m_eff)
                        .map_err(|e| CaseError::new(key, format!("{e}: lower particles.dt or set particles.calibrate_damping = false")))?;
                    if let Some(c) = cal {
                        *law = Law::CalibratedLinear(c);
                    }
                }
            }
        }
        dem.prime();
        Ok(dem)
    }

    /// Mass (kg) and radius (m) of the lightest mobile particle, those still
    /// to be inserted included; infinite mass when there is none.
    fn lightest(&self) -> (f64, f64) {
        let p = &self.particles;
        let mut best: Option<usize> = None;
        for i in 0..p.len() {
            if p.inv_mass[i] > 0.0 && best.is_none_or(|b| p.mass[i] < p.mass[b]) {
                best = Some(i);
            }
        }
        let (mut m, mut r) = match best {
            Some(i) => (p.mass[i], p.radius[i]),
            None => (f64::INFINITY, 1.0),
        };
        if let Some(ins) = &self.inserter {
            if ins.particle_mass < m {
                (m, r) = (ins.particle_mass, 0.5 * ins.spec.diameter);
            }
        }
        (m, r)
    }

    /// Contact times and the step's fraction of them, for the lightest mobile particle.
    pub fn derived(&self, s: &ParticlesSection) -> DemDerived {
        let (m, r) = self.lightest();
        let v = match s.contact {
            ContactSpec::HertzMindlin {
                characteristic_velocity, ..
            } => characteristic_velocity,
            _ => 1.0,
        };
        let tpp = self.pair_law.contact_time(0.5 * m, 0.5 * r, v);
        let tpw = self.wall_law.contact_time(m, r, v);
        DemDerived {
            particles: self.particles.len(),
            contact_time_pp: tpp,
            contact_time_pw: tpw,
            dt_over_tc: s.dt / tpp.min(tpw),
            damping_factor_pp: self.pair_law.damping_factor(),
            damping_factor_pw: self.wall_law.damping_factor(),
        }
    }

    /// Compute the forces of the initial state (the first half kick needs them).
    pub fn prime(&mut self) {
        self.rebuild();
        let p = &self.particles;
        let vmax = p.v.iter().map(|v| v.norm()).fold(0.0, f64::max);
        self.forces(vmax, false);
    }

    /// Rebuild the pair list and lay the wall springs out for it.
    fn rebuild(&mut self) {
        self.list.build(&self.particles);
        let skin = self.list.skin;
        self.wall_springs.layout(&self.particles, &self.walls, skin, 0.5 * skin);
    }

    /// Add a particle after construction (insertion); returns its index.
    pub fn add_particle(&mut self, np: particles::NewParticle) -> usize {
        let i = self.particles.push(np);
        if self.skin_fraction > 0.0 {
            self.list.skin = self.list.skin.max(self.skin_fraction * 2.0 * np.radius);
        }
        if !self.external_force.is_empty() {
            self.external_force.push(Vec3::zeros());
        }
        if !self.implicit_drag.is_empty() {
            self.implicit_drag.push(ImplicitDrag::default());
        }
        if !self.fluid_samples.is_empty() {
            self.fluid_samples.push(FluidSample::NONE);
        }
        self.list.stale = true;
        i
    }

    /// Mobile particles and their mass, kg.
    fn mobile(&self) -> (u64, f64) {
        let p = &self.particles;
        (0..p.len())
            .filter(|&i| !p.is_frozen(i))
            .fold((0, 0.0), |(n, m), i| (n + 1, m + p.mass[i]))
    }

    /// Outlets, then insertion, after `dt` seconds of simulated time: called
    /// between DEM steps (or gas steps when coupled), never inside one.
    pub fn exchange(&mut self, dt: f64) {
        let mut outlets = std::mem::take(&mut self.outlets);
        outlets.remove(self);
        self.outlets = outlets;
        if let Some(mut ins) = self.inserter.take() {
            ins.insert(self, self.time, dt);
            self.inserter = Some(ins);
        }
    }

    /// The solids count so far.
    pub fn solids_budget(&self) -> insertion::SolidsBudget {
        let (held, held_mass) = self.mobile();
        let (inserted, inserted_mass, deferred) = match &self.inserter {
            Some(i) => (i.inserted, i.inserted_mass, i.deferred),
            None => (0, 0.0, 0),
        };
        let removed: Vec<(String, u64)> = self
            .outlets
            .specs
            .iter()
            .zip(&self.outlets.removed)
            .map(|(s, &n)| (s.name.clone(), n))
            .collect();
        let out: u64 = removed.iter().map(|r| r.1).sum();
        insertion::SolidsBudget {
            initial: self.initial_mobile.0,
            inserted,
            removed,
            held,
            deferred,
            initial_mass: self.initial_mobile.1,
            inserted_mass,
            removed_mass: self.outlets.removed_mass.iter().sum(),
            held_mass,
            imbalance: self.initial_mobile.0 as i64 + inserted as i64 - out as i64 - held as i64,
        }
    }

    /// Remove particle `i` (swap-remove).
    pub fn remove_particle(&mut self, i: usize) {
        self.list.stash_history(&self.particles);
        self.wall_springs.stash(&self.particles);
        self.particles.swap_remove(i);
        if !self.external_force.is_empty() {
            self.external_force.swap_remove(i);
        }
        if !self.implicit_drag.is_empty() {
            self.implicit_drag.swap_remove(i);
        }
        if !self.fluid_samples.is_empty() {
            self.fluid_samples.swap_remove(i);
        }
        self.list.stale = true;
    }

    /// Re-sort the particle arrays by linked cell, for memory locality.
    pub fn sort_particles(&mut self) {
        let p = &self.particles;
        if p.is_empty() {
            return;
        }
        let grid = CellGrid::covering(&p.x, 2.0 * p.max_radius() + self.list.skin);
        let mut keys: Vec<(usize, u64, usize)> = (0..p.len()).map(|i| (grid.index(grid.coords(&p.x[i])), p.id[i], i)).collect();
        keys.sort_unstable();
        let order: Vec<usize> = keys.iter().map(|k| k.2).collect();
        self.list.stash_history(&self.particles);
        self.wall_springs.stash(&self.particles);
        self.particles.permute(&order);
        if !self.external_force.is_empty() {
            permute_in_place(&mut self.external_force, &order);
        }
        if !self.implicit_drag.is_empty() {
            permute_in_place(&mut self.implicit_drag, &order);
        }
        if !self.fluid_samples.is_empty() {
            permute_in_place(&mut self.fluid_samples, &order);
        }
        self.list.stale = true;
    }

    /// All forces and torques of the current state; with `kick`, also the
    /// second half kick. `max_speed` (m/s) bounds the window reach.
    fn forces(&mut self, max_speed: f64, kick: bool) -> (ContactStats, ContactStats) {
        let reach = if self.windowed { 2.0 * max_speed * self.dt } else { 0.0 };
        let windowed = self.windowed;
        let partial = self.partial_window;
        // The predicted velocities of `windowed` (see `integrate`), except
        // in the initial state (`prime`), where the velocities are used as they are.
        let predict = windowed && kick;
        let dt = self.dt;
        let p = &mut self.particles;
        let pair = with_law!(&self.pair_law, |l| contacts::pair_forces(
            l,
            p,
            &mut self.list,
            dt,
            windowed,
            partial,
            predict,
            reach
        ));
        let body = contacts::BodyForces {
            gravity: self.gravity,
            external: &self.external_force,
            max_speed,
        };
        let wall = with_law!(&self.wall_law, |l| contacts::particle_forces(
            l,
            p,
            &self.list,
            &self.walls,
            &mut self.wall_springs,
            body,
            dt,
            windowed,
            partial,
            predict,
            kick,
        ));
        (pair, wall)
    }

    /// Advance one DEM step.
    pub fn step(&mut self) -> Result<DemStepInfo, DemError> {
        let dt = self.dt;
        let mut timers = std::mem::take(&mut self.timers);
        let windowed = self.windowed;
        let implicit = !self.implicit_drag.is_empty();
        let drift = timers.time("integration", || {
            if implicit {
                // The first half kick with the drag: as an effective force.
                integrate::drag_kick(&mut self.particles, &mut self.implicit_drag, dt, integrate::DragKick::First);
            }
            integrate::kick_drift(&mut self.particles, dt, windowed, &self.list.x_ref)
        });
        let rebuilt = timers.time("neighbour", || {
            let mut disp2 = drift.max_disp2;
            if self.sort_interval > 0 && self.steps > 0 && self.steps.is_multiple_of(self.sort_interval) {
                self.sort_particles();
                disp2 = f64::INFINITY;
            }
            // Keep a margin for contacts that start inside the impulse window.
            let margin = if windowed { drift.max_speed * dt } else { 0.0 };
            if self.list.needs_rebuild(&self.particles, disp2, margin) {
                self.rebuild();
                true
            } else {
                false
            }
        });
        let (pair, wall) = timers.time("contacts", || self.forces(drift.max_speed, true));
        if implicit {
            // The second half kick redone with the drag.
            timers.time("integration", || {
                integrate::drag_kick(&mut self.particles, &mut self.implicit_drag, dt, integrate::DragKick::Second)
            });
        }
        self.timers = timers;
        self.time += dt;
        self.steps += 1;
        self.particle_steps += self.particles.len() as u64;
        self.last = DemStepInfo { pair, wall, rebuilt };
        for d in 0..3 {
            self.wall_impulse[d] += dt * wall.force[d];
        }
        for st in [&pair, &wall] {
            if st.max_overlap_ratio > self.max_overlap {
                let (a, b) = st.worst.unwrap_or((0, 0));
                return Err(DemError::RunawayOverlap {
                    time: self.time,
                    id_a: a,
                    id_b: if b == u64::MAX { None } else { Some(b) },
                    ratio: st.max_overlap_ratio,
                    limit: self.max_overlap,
                });
            }
        }
        if self.steps.is_multiple_of(64) {
            self.check_finite()?;
        }
        Ok(self.last)
    }

    /// Error on the first particle with a non-finite position or velocity.
    pub fn check_finite(&self) -> Result<(), DemError> {
        let p = &self.particles;
        for i in 0..p.len() {
            let what = if !p.x[i].iter().all(|c| c.is_finite()) {
                "position"
            } else if !p.v[i].iter().all(|c| c.is_finite()) {
                "velocity"
            } else if !p.w[i].iter().all(|c| c.is_finite()) {
                "angular velocity"
            } else {
                continue;
            };
            return Err(DemError::NonFinite {
                time: self.time,
                id: p.id[i],
                what,
            });
        }
        Ok(())
    }
}
