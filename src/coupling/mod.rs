//! The coupling stage: the only module that sees both gas and particles
//! (MODEL.md sections 2–5 and 7).
//!
//! ## One coupled gas step (the order, a documented choice)
//! 1. **map** (particles at `x^n` with velocities `v^n`, gas at `u^n`):
//!    kernel weights of every particle ([`kernel`]; a batch of frozen
//!    particles that have not moved keeps the weights of the last step, the
//!    same bits, see [`Coupling::weights_kept`]); per particle `Re_p` and
//!    the drag coefficient `K_p = 3 pi mu d eps_p F(eps_p, Re_p)` (kg/s, from
//!    the case's drag law), with `eps_p` and `u(r_p)` the particle's
//!    [`crate::dem::FluidSample`] (see "The closures' arguments" below);
//!    per particle and species `Sh`, `k_mt`,
//!    `k_eff = k_r k_mt / (a_v k_mt + k_r)`; then one deposit of the volume
//!    `V_p` as the voidage `eps^{n+1}` of the gas step (floored at
//!    `voidage_floor`, with a warning), of the gas's semi-implicit drag
//!    `drag_coef = sum_p K_p W / V` and explicit force
//!    `force = sum_p K_p v_p W / V` on the staggered velocity volumes, and of
//!    the implicit sink `sink_coef = sum_p rho A_p k_eff W / V` (MODEL.md
//!    section 4).
//! 2. **gas**: momentum with drag `-K u^{n+1} + K v_p^n`, pressure, species.
//! 3. **forces**: `u^{n+1}`, the pressure gradient, `w^{n+1}` and
//!    `eps^{n+1}` interpolated back with the *same* weights: drag
//!    `K_p (u^{n+1}(r_p) - v_p^n)` and pressure force
//!    `-V_p grad p^{n+1}(r_p)`, held fixed as the DEM's external force over the
//!    sub-steps; the species each particle consumed, `rho A_p k_eff w(r_p)`
//!    with `w^{n+1}`, and its surface value `w_p = a_v k_mt w / (a_v k_mt + k_r)`;
//!    and the particle's fluid sample `(eps^{n+1}(r_p), u^{n+1}(r_p))`.
//! 4. **DEM**: `sub_steps` DEM steps (contacts, walls, gravity, fluid force).
//!
//! ## The closures' arguments
//! The drag and mass-transfer laws of step `n` take `eps_p` and `u(r_p)`
//! from the gas the DEM sub-steps of step `n - 1` saw (MODEL.md section 7:
//! "run the DEM sub-steps with the gas fields frozen; drag, Sh and k_mt
//! from interpolated fields"): the fields `eps^n`, `u^n` at the particle's
//! position of the last forces stage, `x^{n-1}`, sampled there with the
//! weights already at hand. Only the particle's own velocity `v^n` in
//! `Re_p` is current. Against sampling `eps^{n+1}` and `u^n` at `x^n` in
//! the map this lags the sample point by one gas step's travel
//! (`v dt`, up to a fifth of a cell in the riser) and the voidage by one gas
//! step, and saves four of the thirteen visits of a particle's weights
//! per gas step; the volume then shares its deposit with the drag and the
//! sinks (one pass, one visit fewer). Conservation is untouched: the gas
//! and the particles use the same `K_p`, `v_p^n` and `alpha`. A particle
//! without a sample (the first step, or inserted since the last one)
//! samples `eps^n` and `u^n` at `x^n` in the map; at the first step that is
//! the voidage of its own position (the initial voidage is mapped when the
//! coupling is built). Checkpoints keep the samples, so a resume continues
//! bit-identically.
//!
//! ## Conservation by construction
//! Deposition and interpolation use the same weights `W`, so
//! `sum_faces V (K_f u_f - f_f) = sum_p K_p (u(r_p) - v_p)`: the momentum the
//! gas loses to drag is the momentum the particles gain, to round-off; the
//! same for the species sink. The particle pressure force interpolates the
//! cell-centred gradient `(g_lo + g_hi) / 2` of the gas's own face gradients
//! (zero on boundary faces, which carry no unknown), so that
//! `sum_p V_p grad p(r_p) + sum_faces V eps_f grad p = sum_faces V grad p`, a
//! boundary term, when `eps_f` is the mean of the two cells (the gas's rule).
//! [`ExchangeReport`] holds the two sides of each balance.
//!
//! Trade-offs of these choices (documented, not hidden): in a cell next to a
//! wall the interpolated pressure gradient normal to the wall is half the
//! interior one (the wall face carries none), and near a wall the velocity of
//! the merged end volume is used, not one reduced towards the no-slip value;
//! the momentum that the particles miss there is taken by the wall, so the
//! budgets still close. The voidage floor, when it acts, breaks the volume
//! balance and the exactness of the pressure pair in that cell (a warning
//! says where and when). The gas sees the voidage of the positions at the
//! start of its step (one gas step of lag).
//!
//! ## The particle side of the drag (`particle_drag`, a case choice)
//! - `explicit` (default): the drag `K_p (u^{n+1}(r_p) - v_p^n)` is held
//!   fixed over the sub-steps, explicit in the particle velocity. A uniform
//!   bed's slip `w = u - v` then evolves over a gas step as
//!   `w' = w (1 - x) / (1 + b)` with `x = K_p dt / m_p` and
//!   `b = beta dt / (eps rho)` (the gas implicit, with its own inertia
//!   `eps rho / dt`), and the particles' velocity differences (those that put
//!   no net momentum on the gas, as many as particles exceed gas unknowns) as
//!   `(1 - x)`: stable for `x < 2`, monotone for `x <= 1`
//!   (stability/drag measures it). The stage stops with an error when a
//!   mobile particle's response time `m_p / K_p` is shorter than the gas
//!   step (`x > 1`, half the stable limit: beyond it the slip overshoots
//!   and changes sign every step).
//! - `semi_implicit`: the drag `K_p (u^{n+1}(r_p) - v_p)` acts in every DEM
//!   half kick, integrated exactly in the particle velocity
//!   ([`crate::dem::integrate::drag_kick`]), with `u^{n+1}(r_p)` and `K_p`
//!   held over the gas step; the external force is then the pressure force
//!   alone. L-stable: no limit on `x`, no guard. Exponential rather than
//!   backward Euler `1/(1 + h K/m)`: the same cost (one `exp_m1` per
//!   particle and half kick), exact for a constant force, and free of the
//!   first-order lag in the slip. What it costs: the two `drag_kick`
//!   passes over the particles per DEM step, and conservation: the gas lost
//!   `dt K_p (u^{n+1} - v_p^n)` (it was solved with `v^n`), the particles
//!   gain `K_p` times the integral of `u - v` over the sub-steps, in which
//!   `v` moves towards `u`. [`ExchangeReport::drag_particles`] and
//!   [`Coupling::f_drag`] are the particles' actual gain (mean force over
//!   the step) in this mode, so the report shows the difference; at a
//!   steady slip the two agree, in a transient they differ by up to the
//!   slip's change times `m_p` (stability/drag measures the momentum drift).

#[cfg(feature = "closures_ab")]
pub mod closures_ab;
pub mod kernel;
pub mod scatter;
pub mod self_induced;

use crate::case::coupling::{MethodSpec, ParticleDragSpec, WallInterpolation};
use crate::case::{CaseError, CouplingSection, GasSection};
use crate::closures::contact::Vec3;
use crate::closures::drag::{self, DragInput, DragLaw, DragModel, LANES};
use crate::closures::mass_transfer::{self, MassTransferLaw, MassTransferModel};
use crate::dem::Dem;
use crate::gas::Gas;
use crate::grid::Grid;
use kernel::{visit_runs, Axis, Gather, Method, PackedGather, Row, WeightTable};
use rayon::prelude::*;
use scatter::{Scatter, Slabs};
use self_induced::SelfInduced;
use std::f64::consts::PI;

/// Typed coupling parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingParams {
    pub drag: DragModel,
    pub mass_transfer: MassTransferModel,
    pub method: Method,
    /// DEM steps per gas step.
    pub sub_steps: usize,
    /// Smallest voidage passed to the gas.
    pub voidage_floor: f64,
    /// Rate constant per gas species for active particles, 1/s.
    pub k_r: Vec<f64>,
    /// Fill [`ExchangeReport`] every step.
    pub budgets: bool,
    /// Particle side of the drag: implicit in the particle velocity.
    pub implicit_particle_drag: bool,
    /// Drag on the undisturbed slip ([`self_induced`]).
    pub self_induced_correction: bool,
    /// The interpolated gas velocity falls linearly to zero at no-slip
    /// walls ([`WallInterpolation::LinearToWall`], [`wall_scaled`]).
    pub linear_to_wall: bool,
}

/// `u` (the gas velocity interpolated to a particle centred at `x`, m) with
/// each component tangential to a no-slip wall face scaled by
/// `min(1, s / (h / 2))`: `s` the distance of `x` to the face, `h` the cell
/// size normal to it ([`WallInterpolation::LinearToWall`]). The face is the
/// boundary face of the side nearest along that axis in the row of cells
/// through `x`; a side with an inflow, outflow or free-slip face there, or a
/// periodic axis, leaves the components alone. Near an edge both walls
/// scale the component along the edge. The gas side of the drag does not
/// see the scaling, so the exchange loses exact conservation there (see
/// [`WallInterpolation::LinearToWall`]).
pub fn wall_scaled(g: &Grid, bc: &crate::grid::Boundaries, x: Vec3, u: Vec3) -> Vec3 {
    use crate::grid::{cell_of, others, FaceBc, Side, Wall};
    let mut out = u;
    let cell = cell_of(g.origin, g.h, g.n, &[x[0], x[1], x[2]]);
    for d in 0..3 {
        if bc.periodic[d] {
            continue;
        }
        let half = 0.5 * g.h[d];
        let lo = x[d] - g.origin[d];
        let hi = g.origin[d] + g.n[d] as f64 * g.h[d] - x[d];
        let (a, b) = others(d);
        for (s, dist) in [(Side::ALL[2 * d], lo), (Side::ALL[2 * d + 1], hi)] {
            if dist >= half {
                continue;
            }
            if bc.face_bc(g, s, cell[a], cell[b]) == FaceBc::Wall(Wall::NoSlip) {
                let f = (dist / half).max(0.0);
                out[a] *= f;
                out[b] *= f;
            }
        }
    }
    out
}

impl CouplingParams {
    pub fn from_section(c: &CouplingSection, gas: &GasSection) -> Self {
        Self {
            drag: c.drag,
            mass_transfer: c.mass_transfer,
            method: match c.method {
                MethodSpec::Kernel => Method::Kernel {
                    half_width_diameters: c.kernel_half_width,
                },
                MethodSpec::Centroid => Method::Centroid,
            },
            sub_steps: c.sub_steps,
            voidage_floor: c.voidage_floor,
            k_r: c.k_r(gas),
            budgets: c.budgets,
            implicit_particle_drag: c.particle_drag == ParticleDragSpec::SemiImplicit,
            self_induced_correction: c.self_induced_correction,
            linear_to_wall: c.wall_interpolation == WallInterpolation::LinearToWall,
        }
    }
}

/// Per-particle diagnostics of the last gas step, in particle storage order
/// at the time of the mapping (`id` names them).
#[derive(Debug, Clone, Default)]
pub struct Diagnostics {
    pub id: Vec<u64>,
    /// Interpolated voidage.
    pub eps: Vec<f64>,
    /// `eps rho |u - v| d / mu`.
    pub re: Vec<f64>,
    /// Drag `F`.
    pub f: Vec<f64>,
    /// Per species: Sherwood number.
    pub sh: Vec<Vec<f64>>,
    /// Per species: mass-transfer coefficient, m/s.
    pub k_mt: Vec<Vec<f64>>,
    /// Per species: surface mass fraction.
    pub w_p: Vec<Vec<f64>>,
    /// Per species: mass consumed over the gas step, kg.
    pub consumed: Vec<Vec<f64>>,
}

impl Diagnostics {
    /// For each particle id of `ids` (a store's current order), the slot of
    /// its diagnostics: they are in the storage order of the mapping, and the
    /// DEM sub-steps may have re-sorted the store since (`None`: inserted
    /// since the mapping).
    pub fn slots(&self, ids: &[u64]) -> Vec<Option<usize>> {
        if self.id == ids {
            return (0..ids.len()).map(Some).collect();
        }
        let slot: std::collections::HashMap<u64, usize> = self.id.iter().enumerate().map(|(k, &id)| (id, k)).collect();
        ids.iter().map(|id| slot.get(id).copied()).collect()
    }
}

/// The two sides of each exchange over the last gas step (with
/// [`CouplingParams::budgets`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExchangeReport {
    /// Drag impulse received by the particles, `dt sum_p K_p (u(r_p) - v_p)`, N s.
    pub drag_particles: [f64; 3],
    /// Drag impulse the gas lost, `dt sum_faces V (K_f u_f - f_f)`, N s.
    pub drag_gas: [f64; 3],
    /// `dt sum_p (-V_p grad p(r_p))`, N s.
    pub pressure_particles: [f64; 3],
    /// `dt sum_faces V (-eps_f grad p)`, N s.
    pub pressure_gas: [f64; 3],
    /// `dt sum_faces V (-grad p)`, N s: what the two pressure terms must sum to.
    pub pressure_boundary: [f64; 3],
    /// Per species, consumed by the particles (their sum), kg.
    pub species_particles: Vec<f64>,
    /// Per species, consumed in the gas (its sink), kg.
    pub species_gas: Vec<f64>,
    /// `sum_cells V (1 - eps)` before the floor, m^3.
    pub deposited_volume: f64,
    /// `sum_p V_p`, m^3.
    pub particle_volume: f64,
    /// Cells where the voidage floor acted this step.
    pub floored_cells: usize,
}

/// Why a coupled step failed.
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingError {
    pub time: f64,
    pub message: String,
}

impl std::fmt::Display for CouplingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "coupling at t = {:.6e} s: {}", self.time, self.message)
    }
}

impl std::error::Error for CouplingError {}

/// The coupling state: parameters, weights and per-particle exchange terms.
pub struct Coupling {
    pub params: CouplingParams,
    axes: [Axis; 3],
    pub(crate) weights: WeightTable,
    /// Drag coefficient `K_p`, kg/s.
    pub k_drag: Vec<f64>,
    /// The particle velocity the deposition used, m/s.
    pub(crate) v_dep: Vec<Vec3>,
    /// The gas velocity `u^{n+1}` at each particle, m/s.
    pub(crate) u_p: Vec<Vec3>,
    /// Drag force of the last step on each particle, N.
    pub f_drag: Vec<Vec3>,
    /// Pressure-gradient force of the last step on each particle, N.
    pub f_pressure: Vec<Vec3>,
    /// Per species: the implicit sink coefficient `rho A_p k_eff`, kg/s.
    alpha: Vec<Vec<f64>>,
    pub diag: Diagnostics,
    pub last: ExchangeReport,
    /// Voidage-floor warnings (the first 20).
    pub warnings: Vec<String>,
    /// Gas steps in which the floor acted.
    pub floor_steps: u64,
    /// The explicit drag's response-time guard (on; stability checks turn
    /// it off to find the limit itself).
    pub response_guard: bool,
    /// The self-induced velocity correction, when the case asks for it.
    self_induced: Option<SelfInduced>,
    /// Per particle: the self-induced fraction `x` of its undisturbed slip
    /// (see [`self_induced`]; zero without the correction).
    pub self_induced_x: Vec<f64>,
    /// Whether the correction's dense-neighbourhood warning was given.
    self_induced_warned: bool,
    /// Per-slab particle lists of the parallel scatter ([`scatter`]).
    slabs: Slabs,
    /// Rows whose weights the last step kept (their particles had not
    /// moved since the step before).
    pub weights_kept: usize,
    /// Scratch: the cell-centred pressure gradient of the gas, Pa/m.
    /// (Packed per cell with the first species' mass fraction, `[dp/dx,
    /// dp/dy, dp/dz, w]`: the forces stage gathers all four in one load
    /// per cell.)
    grad_p: Vec<[f64; 4]>,
    /// Scratch: the first two species' gas mass fractions at each
    /// particle, gathered with the pressure gradient (the same cells and
    /// weights).
    w_gathered: Vec<[f64; 2]>,
    /// Scratch of the voidage floor: per particle chunk the volume, per
    /// z-plane [`PlaneFloor`] (kept between steps: no allocation per step).
    floor_scratch: (Vec<f64>, Vec<PlaneFloor>),
    /// Wall time of each pass of [`Coupling::map`] and
    /// [`Coupling::forces`] (`coupling.weights`,
    /// `coupling.closures`, `coupling.deposit`;
    /// `coupling.grad_p`, `coupling.gathers`, `coupling.exchange`): the
    /// summary's `coupling_stages`.
    pub timers: crate::timers::StageTimers,
}

/// The largest `value(i)` over `0..n` (those that are `Some`), and among
/// equals the first `i`: the same whatever the thread count; `(0, MAX)`
/// when none exceeds zero.
fn largest(n: usize, value: impl Fn(usize) -> Option<f64> + Sync) -> (f64, usize) {
    (0..n).into_par_iter().filter_map(|i| value(i).map(|v| (v, i))).reduce(
        || (0.0, usize::MAX),
        |a, b| if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a },
    )
}

/// Wrap or clamp nothing: the axes of a grid.
fn axes_of(g: &Grid, periodic: [bool; 3]) -> [Axis; 3] {
    std::array::from_fn(|d| Axis {
        x0: g.origin[d],
        h: g.h[d],
        n: g.n[d],
        periodic: periodic[d],
    })
}

/// A z-plane's part of the voidage floor: the deposited solid fraction
/// summed over its cells, the cells floored, and the first of them with the
/// voidage the particles left there.
type PlaneFloor = (f64, usize, Option<([isize; 3], f64)>);

/// What one species' sink closure needs.
#[derive(Debug, Clone, Copy)]
struct SinkSpec {
    /// Diffusivity `D_AB`, m^2/s.
    d_ab: f64,
    /// Rate constant for active particles, 1/s.
    k_r: f64,
    /// `Sc^(1/3)`, formed once per species.
    sc_cbrt: f64,
}

impl SinkSpec {
    /// `(alpha, Sh, k_mt)` of [`LANES`] particles of diameters `d` (m):
    /// the implicit sink coefficient `alpha = rho A_p k_eff` (kg/s) with
    /// `k_eff = k_r k_mt / (a_v k_mt + k_r)` (zero for an inert particle),
    /// the Sherwood number and `k_mt = Sh D_AB / d` (m/s), lane by lane.
    #[inline(always)]
    fn sink<M: MassTransferLaw>(&self, law: &M, rho: f64, d: Lanes, active: [bool; LANES], eps: Lanes, re: Lanes) -> [Lanes; 3] {
        let sh = law.sh_lanes(eps, re, self.sc_cbrt);
        let mut out = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let k = sh[l] * self.d_ab / d[l];
            out[0][l] = self.alpha(rho, d[l], active[l], k);
            out[1][l] = sh[l];
            out[2][l] = k;
        }
        out
    }

    /// The implicit sink coefficient `alpha = rho A_p k_eff` (kg/s) of a
    /// particle of diameter `d` (m) with mass-transfer coefficient `k`
    /// (m/s), zero for an inert one.
    #[inline(always)]
    fn alpha(&self, rho: f64, d: f64, active: bool, k: f64) -> f64 {
        let kr = if active { self.k_r } else { 0.0 };
        let av = 6.0 / d;
        let k_eff = if kr > 0.0 { kr * k / (av * k + kr) } else { 0.0 };
        rho * PI * d * d * k_eff
    }
}

/// One value per lane of a batch of particles.
type Lanes = [f64; LANES];

/// Along a run of cells from flat index `c0` (stride `s` to the neighbours
/// along the axis, spacing `h`, m), the cell-centred gradient
/// `out[a][lane] = (g_lo + g_hi) / 2` of the face gradients
/// `(p_hi - p_lo) / h`, a face without an unknown (`ok`, low and high)
/// counting zero.
#[inline(always)]
fn half_sums(out: &mut [[f64; 4]], lane: usize, pr: &[f64], c0: usize, s: usize, h: f64, ok: (bool, bool)) {
    let m = out.len();
    if m == 0 {
        return;
    }
    let (lo, mid, hi) = (&pr[c0 - s..c0 - s + m], &pr[c0..c0 + m], &pr[c0 + s..c0 + s + m]);
    let runs = out.iter_mut().zip(lo.iter().zip(mid.iter().zip(hi)));
    // The same sums as with both faces written out (`x + 0.0` is not `x`
    // for `x = -0.0`).
    match ok {
        (true, true) => runs.for_each(|(o, (a, (b, c)))| o[lane] = 0.5 * ((b - a) / h + (c - b) / h)),
        (true, false) => runs.for_each(|(o, (a, (b, _)))| o[lane] = 0.5 * ((b - a) / h + 0.0)),
        (false, true) => runs.for_each(|(o, (_, (b, c)))| o[lane] = 0.5 * (0.0 + (c - b) / h)),
        (false, false) => out.iter_mut().for_each(|o| o[lane] = 0.5 * (0.0 + 0.0)),
    }
}

impl Coupling {
    /// Build the coupling of `dem` and `gas`, check the kernel against the
    /// grid, draw the active labels, and map the initial voidage into both
    /// `gas.eps` and `gas.eps_next`.
    pub fn new(params: CouplingParams, active_fraction: f64, seed: u64, gas: &mut Gas, dem: &mut Dem) -> Result<Coupling, CaseError> {
        let axes = axes_of(&gas.grid, gas.bc.periodic);
        // Slabs at least as thick as the z-planes one particle's kernel
        // spans (cells and staggered volumes): then every particle fits one.
        let mut thickness = 2;
        if let Method::Kernel { half_width_diameters } = params.method {
            let dmax = 2.0 * dem.particles.max_radius();
            let a = half_width_diameters * dmax;
            thickness = kernel::max_span(a, axes[2].h);
            for (d, ax) in axes.iter().enumerate() {
                kernel::check_width(ax, a).map_err(|m| {
                    CaseError::new(
                        "coupling.kernel_half_width",
                        format!(
                            "direction {}: {m} (half-width {half_width_diameters} x d = {dmax:e} m)",
                            ["x", "y", "z"][d]
                        ),
                    )
                })?;
            }
        }
        let ns = gas.species.len();
        if params.k_r.len() != ns {
            return Err(CaseError::new("coupling.reactions", "one k_r per gas species is needed"));
        }
        // Active labels, drawn once from the case's seed (id order), for the
        // particles their source made reactive (a fixed bend may be inert).
        if active_fraction < 1.0 {
            let mut rng = crate::rng::Rng::new(seed ^ 0x5eed_ac71);
            let p = &mut dem.particles;
            let mut order: Vec<usize> = (0..p.len()).collect();
            order.sort_unstable_by_key(|&i| p.id[i]);
            for i in order {
                let draw = rng.uniform() < active_fraction;
                p.active[i] &= draw;
            }
        }
        let method = params.method;
        let self_induced = if params.self_induced_correction {
            let si = Self::self_induced_for(method, gas, dem);
            let (x, r) = si.largest_stokes_ratio(&dem.particles.radius);
            if x > self_induced::MAX_RATIO {
                return Err(CaseError::new(
                    "coupling.self_induced_correction",
                    format!(
                        "a particle of diameter {:e} m would lose {x:.3} of its Stokes slip to its own disturbance on these cells (above {}): the estimate of a weakly disturbed flow does not hold; widen coupling.kernel_half_width or coarsen the grid",
                        2.0 * r,
                        self_induced::MAX_RATIO
                    ),
                ));
            }
            Some(si)
        } else {
            None
        };
        let mut c = Coupling {
            self_induced,
            self_induced_x: Vec::new(),
            self_induced_warned: false,
            params,
            axes,
            weights: WeightTable::new(&axes, Self::half_width(method, dem.particles.max_radius())),
            k_drag: Vec::new(),
            v_dep: Vec::new(),
            u_p: Vec::new(),
            w_gathered: Vec::new(),
            f_drag: Vec::new(),
            f_pressure: Vec::new(),
            alpha: vec![Vec::new(); ns],
            diag: Diagnostics {
                sh: vec![Vec::new(); ns],
                k_mt: vec![Vec::new(); ns],
                w_p: vec![Vec::new(); ns],
                consumed: vec![Vec::new(); ns],
                ..Default::default()
            },
            last: ExchangeReport::default(),
            warnings: Vec::new(),
            floor_steps: 0,
            response_guard: true,
            slabs: Slabs::new(gas.grid.plane(), gas.grid.len(), thickness),
            weights_kept: 0,
            grad_p: Default::default(),
            floor_scratch: Default::default(),
            timers: Default::default(),
        };
        // The species' explicit sink rates, and the sink coefficients of
        // the species that do not react, are zero in a coupled run: set
        // once here (nothing else writes them), not by every deposit.
        for (s, sp) in gas.species.iter_mut().enumerate() {
            sp.sink_rate.fill(0.0);
            if c.params.k_r[s] == 0.0 {
                sp.sink_coef.fill(0.0);
            }
        }
        c.resize(dem.particles.len());
        c.compute_weights(dem);
        // The drag and sink coefficients are still zero: only the voidage.
        c.deposit(gas, dem);
        gas.eps.copy_from_slice(&gas.eps_next);
        Ok(c)
    }

    /// The self-induced correction's state for `method` on the gas's grid,
    /// with the mobilities of the particles present.
    fn self_induced_for(method: Method, gas: &Gas, dem: &Dem) -> SelfInduced {
        let hw = match method {
            Method::Kernel { half_width_diameters } => Some(half_width_diameters),
            Method::Centroid => None,
        };
        let mut si = SelfInduced::new(hw, gas.grid.h, gas.params.mu, gas.params.rho);
        si.prepare(&dem.particles.radius);
        si
    }

    /// The largest fraction of its Stokes slip that a lone particle of the
    /// present sizes loses to its own disturbance on this grid with this
    /// mapping, over the axes ([`self_induced`]; whether the correction is on
    /// or not: what it would remove); `None` without particles. `cfddem
    /// check` prints it.
    pub fn stokes_self_induced_fraction(&self, gas: &Gas, dem: &Dem) -> Option<f64> {
        let r = &dem.particles.radius;
        if r.is_empty() {
            return None;
        }
        // The correction's own state when it is on (its table covers the
        // sizes map has seen; `prepare` adds any inserted since).
        let mut si = self
            .self_induced
            .clone()
            .unwrap_or_else(|| Self::self_induced_for(self.params.method, gas, dem));
        si.prepare(r);
        Some(si.largest_stokes_ratio(r).0)
    }

    fn resize(&mut self, n: usize) {
        if self.weights.len() == n {
            return;
        }
        self.weights.resize(n);
        self.k_drag.resize(n, 0.0);
        self.self_induced_x.resize(n, 0.0);
        self.v_dep.resize(n, Vec3::zeros());
        self.u_p.resize(n, Vec3::zeros());
        self.w_gathered.resize(n, [0.0; 2]);
        self.f_drag.resize(n, Vec3::zeros());
        self.f_pressure.resize(n, Vec3::zeros());
        for v in self.alpha.iter_mut() {
            v.resize(n, 0.0);
        }
        let dg = &mut self.diag;
        dg.id.resize(n, 0);
        dg.eps.resize(n, 1.0);
        dg.re.resize(n, 0.0);
        dg.f.resize(n, 0.0);
        for v in dg
            .sh
            .iter_mut()
            .chain(dg.k_mt.iter_mut())
            .chain(dg.w_p.iter_mut())
            .chain(dg.consumed.iter_mut())
        {
            v.resize(n, 0.0);
        }
    }

    /// The kernel half-width of a particle of radius `r` (m), `None` for the centroid method.
    #[inline]
    fn half_width(method: Method, r: f64) -> Option<f64> {
        match method {
            Method::Kernel { half_width_diameters } => Some(half_width_diameters * 2.0 * r),
            Method::Centroid => None,
        }
    }

    /// Forget the kept weights: the next map computes every particle's, as
    /// if all had moved (for benches and profiles that repeat the map of
    /// particles at rest).
    pub fn forget_weights(&mut self) {
        self.weights.forget();
    }

    /// Every particle's weights, and its slab of the parallel scatter: the
    /// z-planes it writes to are those of its cell and staggered-z volumes
    /// (ghost-padded plane numbers; both layouts are the cells').
    fn compute_weights(&mut self, dem: &Dem) {
        let p = &dem.particles;
        let (axes, method) = (self.axes, self.params.method);
        let ng = crate::grid::NG;
        let t = self.slabs.thickness();
        // Room in the table for the widest kernel now present (particles
        // may have been inserted since the last step).
        self.weights.reserve_width(&axes, Self::half_width(method, p.max_radius()));
        self.weights.resize(p.len());
        let slab_of = self.slabs.slab_of_mut(self.weights.len());
        // A batch of frozen particles whose rows were computed from the same
        // positions and half-widths keeps its weights and slabs (the
        // riser's bend, fixed beds): the same bits as computing them anew.
        // Particles moved to other rows (sorting, removal) mismatch there
        // and are computed.
        let set = |c: usize, mut rows: kernel::RowsMut, s: &mut [u32]| {
            let i0 = c * kernel::LANES;
            rows.set(
                &axes,
                |l| {
                    let x = p.x[i0 + l];
                    [x[0], x[1], x[2]]
                },
                |l| Self::half_width(method, p.radius[i0 + l]),
                |l, z| {
                    let planes = z.map(|(lo, hi)| (lo as usize + ng, hi as usize + ng));
                    s[l] = Slabs::slab_for(t, planes);
                },
            );
        };
        // Without frozen particles (one pass over the masses) no row is
        // keyed, and a moving particle's row costs nothing more.
        let kept = if (0..p.len()).into_par_iter().any(|i| p.is_frozen(i)) {
            // Only frozen particles are keyed (the check costs a moving one
            // a flag test), and by position too, so that a frozen particle
            // moved by hand is not missed.
            let key = |i: usize| {
                p.is_frozen(i)
                    .then(|| kernel::WeightTable::key([p.x[i][0], p.x[i][1], p.x[i][2]], Self::half_width(method, p.radius[i])))
            };
            self.weights
                .par_batches_keyed_mut(key)
                .zip(slab_of.par_chunks_mut(kernel::LANES))
                .enumerate()
                .map(|(c, ((rows, same), s))| {
                    if same {
                        return rows.len();
                    }
                    set(c, rows, s);
                    0
                })
                .sum::<usize>()
        } else {
            self.weights.forget();
            self.weights
                .par_batches_mut()
                .zip(slab_of.par_chunks_mut(kernel::LANES))
                .enumerate()
                .for_each(|(c, (rows, s))| set(c, rows, s));
            0
        };
        self.weights_kept = kept;
        self.slabs.sort();
    }

    /// The voidage floor on `gas.eps_next` (which holds the deposited solid
    /// fraction `sum_p V_p W / V` when called), with its warning, and the
    /// volume balance of the report.
    fn floor_voidage(&mut self, gas: &mut Gas, dem: &Dem) {
        let g = &gas.grid;
        let phi = &mut gas.eps_next;
        // Sums over fixed chunks and planes, added in order: the same bits
        // whatever the thread count.
        let scratch = &mut self.floor_scratch;
        dem.particles
            .radius
            .par_chunks(4096)
            .map(|rs| rs.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum::<f64>())
            .collect_into_vec(&mut scratch.0);
        let vol: f64 = scratch.0.iter().sum();
        let floor = self.params.voidage_floor;
        let plane = g.plane();
        let ng = crate::grid::NG as isize;
        // Per z-plane: the deposited fraction, the floored cells, the first.
        phi.par_chunks_mut(plane)
            .enumerate()
            .map(|(kk, out)| {
                let k = kk as isize - ng;
                let mut r: PlaneFloor = (0.0, 0, None);
                if k < 0 || k >= g.n[2] as isize {
                    return r;
                }
                for j in 0..g.n[1] as isize {
                    let row = g.idx(0, j, k) - kk * plane;
                    for (i, v) in out[row..row + g.n[0]].iter_mut().enumerate() {
                        r.0 += *v;
                        let e = 1.0 - *v;
                        if e < floor {
                            r.1 += 1;
                            if r.2.is_none() {
                                r.2 = Some(([i as isize, j, k], e));
                            }
                            *v = floor;
                        } else {
                            *v = e;
                        }
                    }
                }
                r
            })
            .collect_into_vec(&mut scratch.1);
        let per_plane = &scratch.1;
        let deposited: f64 = per_plane.iter().map(|r| r.0).sum();
        let floored: usize = per_plane.iter().map(|r| r.1).sum();
        let first = per_plane.iter().find_map(|r| r.2);
        self.last.deposited_volume = deposited * g.cell_volume();
        self.last.particle_volume = vol;
        self.last.floored_cells = floored;
        if let Some((cell, e)) = first {
            self.floor_steps += 1;
            if self.warnings.len() < 20 {
                let m = format!(
                    "warning: voidage floor {floor} applied in {floored} cell(s) at t = {:.6e} s (gas step {}); first at cell {cell:?}, where the particles leave eps = {e:.4}; volume is not conserved there",
                    gas.time, gas.steps
                );
                eprintln!("{m}");
                self.warnings.push(m);
            }
        }
    }

    /// Stage 1: weights, voidage, drag coefficients and species sinks onto
    /// the gas (see the module docs).
    pub fn map(&mut self, gas: &mut Gas, dem: &Dem) -> Result<(), CouplingError> {
        self.resize(dem.particles.len());
        let mut timers = std::mem::take(&mut self.timers);
        timers.time("coupling.weights", || self.compute_weights(dem));
        if let Some(si) = self.self_induced.as_mut() {
            // Radii inserted since the last step.
            si.prepare(&dem.particles.radius);
        }
        let guard = timers.time("coupling.closures", || {
            match self.params.drag {
                DragModel::Beetstra2007 => self.closures_with(drag::Beetstra2007, gas, dem),
                DragModel::WenYu1966 => self.closures_with(drag::WenYu1966, gas, dem),
                DragModel::Gidaspow1994 => self.closures_with(drag::Gidaspow1994, gas, dem),
                DragModel::DiFelice1994 => self.closures_with(drag::DiFelice1994, gas, dem),
                DragModel::KochHill2001 => self.closures_with(drag::KochHill2001, gas, dem),
                DragModel::SchillerNaumann1935 => self.closures_with(drag::SchillerNaumann1935, gas, dem),
            }
            if self.self_induced.is_some() {
                self.check_self_induced(gas, dem)?;
            }
            if self.response_guard && !self.params.implicit_particle_drag {
                self.check_response_time(gas, dem)
            } else {
                Ok(())
            }
        });
        if let Err(e) = guard {
            self.timers = timers;
            return Err(e);
        }
        timers.time("coupling.deposit", || self.deposit(gas, dem));
        self.timers = timers;
        Ok(())
    }

    /// Interpolate a face field (component `d`) at a particle.
    #[inline(always)]
    fn interp(g: &Grid, w: &Row, comp: Option<usize>, field: &[f64]) -> f64 {
        let mut v = Gather::new([field]);
        visit_runs(w, comp, g, &mut v);
        v.s[0]
    }

    /// The gas velocity at a particle, each component on its own volumes.
    #[inline(always)]
    fn interp_u(g: &Grid, w: &Row, u: &[crate::grid::Field; 3]) -> Vec3 {
        Vec3::new(
            Self::interp(g, w, Some(0), &u[0]),
            Self::interp(g, w, Some(1), &u[1]),
            Self::interp(g, w, Some(2), &u[2]),
        )
    }

    /// The gas velocity at a particle centred at `x` (m): [`Self::interp_u`],
    /// then [`wall_scaled`] when the case asks for it (`linear_to_wall`).
    #[inline]
    fn gas_u_at(linear_to_wall: bool, gas: &Gas, w: &Row, x: Vec3) -> Vec3 {
        let ug = Self::interp_u(&gas.grid, w, &gas.u);
        if linear_to_wall {
            wall_scaled(&gas.grid, &gas.bc, x, ug)
        } else {
            ug
        }
    }

    /// [`Coupling::closures`] with the case's mass-transfer law.
    fn closures_with<L: DragLaw>(&mut self, law: L, gas: &Gas, dem: &Dem) {
        #[cfg(feature = "closures_ab")]
        if closures_ab::LIBM.load(std::sync::atomic::Ordering::Relaxed) {
            return self.closures_libm(gas, dem);
        }
        match self.params.mass_transfer {
            MassTransferModel::Gunn1978 => self.closures(law, mass_transfer::Gunn1978, gas, dem),
            MassTransferModel::Froessling1938 => self.closures(law, mass_transfer::Froessling1938, gas, dem),
            MassTransferModel::RanzMarshall1952 => self.closures(law, mass_transfer::RanzMarshall1952, gas, dem),
        }
    }

    /// Per particle `eps_p`, `u(r_p)` (its fluid sample), `Re_p`, the drag
    /// `F` and `K_p = 3 pi mu d eps_p F`; per particle and species `Sh`,
    /// `k_mt` and the implicit sink coefficient `alpha = rho A_p k_eff`
    /// (kg/s). The first species in the same pass as the drag, the others
    /// one pass each; [`LANES`] particles at a time (the laws' `_lanes`
    /// forms: their powers as vector code), a short last batch padded with
    /// its last particle.
    fn closures<L: DragLaw, M: MassTransferLaw>(&mut self, law: L, mt: M, gas: &Gas, dem: &Dem) {
        let g = &gas.grid;
        let (rho, mu) = (gas.params.rho, gas.params.mu);
        let p = &dem.particles;
        let samples = &dem.fluid_samples;
        // Where a particle has no sample (inserted since the last gas step,
        // or the first step), the same fields at its present position.
        let eps_f = &gas.eps;
        let ws = &self.weights;
        let si = self.self_induced.as_ref();
        let ltw = self.params.linear_to_wall;
        // Particle `i0 + l` of a batch of `m`; the padding repeats the last.
        let at = |i0: usize, m: usize| move |l: usize| i0 + l.min(m - 1);
        let batch = |i0: usize, m: usize| {
            let i = at(i0, m);
            let mut eps = [0.0; LANES];
            let mut re = [0.0; LANES];
            let mut d = [0.0; LANES];
            let mut v = [Vec3::zeros(); LANES];
            let mut w = [Vec3::zeros(); LANES];
            for l in 0..LANES {
                let (e, ug) = match samples.get(i(l)) {
                    Some(s) if s.is_set() => (s.eps, s.u),
                    _ => {
                        let w = &ws.row(i(l));
                        (Self::interp(g, w, None, eps_f), Self::gas_u_at(ltw, gas, w, p.x[i(l)]))
                    }
                };
                v[l] = p.v[i(l)];
                d[l] = 2.0 * p.radius[i(l)];
                eps[l] = e;
                w[l] = ug - v[l];
                re[l] = e * rho * w[l].norm() * d[l] / mu;
            }
            let mut f = law.f_lanes(eps, re);
            let mut k: Lanes = std::array::from_fn(|l| 3.0 * PI * mu * d[l] * eps[l] * f[l]);
            let mut x = [0.0; LANES];
            if let Some(si) = si {
                // The drag on the undisturbed slip (the laws' own scalar
                // form: this path is not the hot one).
                for l in 0..LANES {
                    let m = si.mobility(p.radius[i(l)]);
                    let law_f = |r: f64| law.f(DragInput { eps: eps[l], re: r });
                    (k[l], re[l], f[l], x[l]) = si.correct([w[l][0], w[l][1], w[l][2]], re[l], eps[l], d[l], m, law_f);
                }
            }
            (k, v, eps, re, f, d, x)
        };
        let active = |i0: usize, m: usize| {
            let i = at(i0, m);
            std::array::from_fn::<bool, LANES, _>(|l| p.active[i(l)])
        };
        let sink = |s: usize| SinkSpec {
            d_ab: gas.species[s].d_ab,
            k_r: self.params.k_r[s],
            sc_cbrt: (mu / (rho * gas.species[s].d_ab)).cbrt(),
        };
        let first = (!gas.species.is_empty()).then(|| sink(0));
        let dg = &mut self.diag;
        let drag_out = self
            .k_drag
            .par_chunks_mut(LANES)
            .zip(self.v_dep.par_chunks_mut(LANES).zip(self.self_induced_x.par_chunks_mut(LANES)))
            .zip(dg.eps.par_chunks_mut(LANES).zip(dg.re.par_chunks_mut(LANES)))
            .zip(dg.f.par_chunks_mut(LANES).zip(dg.id.par_chunks_mut(LANES)));
        // k_drag, v_dep, the self-induced fraction and the diagnostics eps,
        // re, F, id of a batch.
        type DragChunks<'a> = (
            &'a mut [f64],
            (&'a mut [Vec3], &'a mut [f64]),
            &'a mut [f64],
            &'a mut [f64],
            &'a mut [f64],
            &'a mut [u64],
        );
        // The batch's drag outputs, the first `m` lanes.
        let put = |i0: usize, (kc, (vc, xc), ec, rc, fc, ic): DragChunks| {
            let m = kc.len();
            let (k, v, eps, re, f, d, x) = batch(i0, m);
            for l in 0..m {
                (kc[l], vc[l], xc[l], ec[l], rc[l], fc[l]) = (k[l], v[l], x[l], eps[l], re[l], f[l]);
                ic[l] = p.id[i0 + l];
            }
            (eps, re, d)
        };
        match (first, self.alpha.first_mut(), dg.sh.first_mut(), dg.k_mt.first_mut()) {
            (Some(sp), Some(al), Some(sh), Some(km)) => drag_out
                .zip(al.par_chunks_mut(LANES).zip(sh.par_chunks_mut(LANES).zip(km.par_chunks_mut(LANES))))
                .enumerate()
                .for_each(|(c, ((((kc, vc), (ec, rc)), (fc, ic)), (al, (sh, km))))| {
                    let i0 = c * LANES;
                    let m = kc.len();
                    let (eps, re, d) = put(i0, (kc, vc, ec, rc, fc, ic));
                    let [a, s, k] = sp.sink(&mt, rho, d, active(i0, m), eps, re);
                    for l in 0..m {
                        (al[l], sh[l], km[l]) = (a[l], s[l], k[l]);
                    }
                }),
            _ => drag_out.enumerate().for_each(|(c, (((kc, vc), (ec, rc)), (fc, ic)))| {
                put(c * LANES, (kc, vc, ec, rc, fc, ic));
            }),
        }
        for s in 1..gas.species.len() {
            let sp = sink(s);
            // A species with the diffusivity of an earlier one has its Sh
            // and k_mt (the same law of the same arguments: the same bits):
            // copied, and only the sink coefficient formed (the riser's
            // tracer and ozone).
            let d_bits = gas.species[s].d_ab.to_bits();
            if let Some(twin) = (0..s).find(|&q| gas.species[q].d_ab.to_bits() == d_bits) {
                let dg = &mut self.diag;
                for v in [&mut dg.sh, &mut dg.k_mt] {
                    let (done, rest) = v.split_at_mut(s);
                    rest[0].copy_from_slice(&done[twin]);
                }
                let km = &dg.k_mt[s];
                self.alpha[s].par_iter_mut().enumerate().for_each(|(i, al)| {
                    *al = sp.alpha(rho, 2.0 * p.radius[i], p.active[i], km[i]);
                });
                continue;
            }
            let (eps, re) = (&self.diag.eps, &self.diag.re);
            self.alpha[s]
                .par_chunks_mut(LANES)
                .zip(self.diag.sh[s].par_chunks_mut(LANES).zip(self.diag.k_mt[s].par_chunks_mut(LANES)))
                .enumerate()
                .for_each(|(c, (al, (sh, km)))| {
                    let (i0, m) = (c * LANES, al.len());
                    let i = at(i0, m);
                    let lanes = |v: &[f64]| std::array::from_fn::<f64, LANES, _>(|l| v[i(l)]);
                    let d = lanes(&p.radius).map(|r| 2.0 * r);
                    let [a, s, k] = sp.sink(&mt, rho, d, active(i0, m), lanes(eps), lanes(re));
                    for l in 0..m {
                        (al[l], sh[l], km[l]) = (a[l], s[l], k[l]);
                    }
                });
        }
    }

    /// The self-induced correction's bound on the fraction `x`, and a
    /// warning (once per run) where it acts in a dense neighbourhood.
    fn check_self_induced(&mut self, gas: &Gas, dem: &Dem) -> Result<(), CouplingError> {
        let p = &dem.particles;
        if !self.self_induced_warned {
            let densest = largest(p.len(), |i| (self.self_induced_x[i] > 0.0).then(|| 1.0 - self.diag.eps[i]));
            if densest.0 > 1.0 - self_induced::DILUTE_EPS {
                let i = densest.1;
                let m = format!(
                    "warning: the self-induced correction acts at eps_p = {:.4} (particle {}, t = {:.6e} s, gas step {}), below {}: it assumes a particle alone in its kernel's neighbourhood; in a suspension the drag laws take the volume-averaged velocity, which holds the disturbances (said once per run)",
                    self.diag.eps[i],
                    p.id[i],
                    gas.time,
                    gas.steps,
                    self_induced::DILUTE_EPS
                );
                eprintln!("{m}");
                self.warnings.push(m);
                self.self_induced_warned = true;
            }
        }
        let worst = largest(p.len(), |i| Some(self.self_induced_x[i]));
        if worst.0 > self_induced::MAX_RATIO {
            let i = worst.1;
            return Err(CouplingError {
                time: gas.time,
                message: format!(
                    "particle {} (eps_p = {:.4}, Re_p = {:.4e}) would lose {:.3} of its slip to its own disturbance, above {}: coupling.self_induced_correction is for dilute flows with a kernel the drag can spread over; turn it off here or widen coupling.kernel_half_width",
                    p.id[i],
                    self.diag.eps[i],
                    self.diag.re[i],
                    worst.0,
                    self_induced::MAX_RATIO
                ),
            });
        }
        Ok(())
    }

    fn check_response_time(&self, gas: &Gas, dem: &Dem) -> Result<(), CouplingError> {
        let p = &dem.particles;
        let dt = gas.params.dt;
        // The largest `K dt / m` of the mobile particles.
        let worst = largest(p.len(), |i| (p.inv_mass[i] > 0.0).then(|| self.k_drag[i] * p.inv_mass[i] * dt));
        if worst.0 > 1.0 {
            let i = worst.1;
            return Err(CouplingError {
                time: gas.time,
                message: format!(
                    "particle {} has a drag response time m_p/K_p = {:e} s, shorter than the gas step {dt:e} s; the explicit particle-side drag would be unstable: reduce gas.dt (and particles.dt)",
                    p.id[i],
                    1.0 / (self.k_drag[i] * p.inv_mass[i])
                ),
            });
        }
        Ok(())
    }

    /// Deposit onto the gas in one parallel scatter ([`scatter`]): the
    /// particles' volume `V_p W / V` (the voidage `eps^{n+1}` of the gas step,
    /// then floored), per velocity component the drag coefficient `K_p W / V`
    /// and the explicit force `K_p v_p W / V`, and per reacting species the
    /// sink coefficient `alpha W / V`. The volume and the first reacting
    /// species' sink share one visit of the cell weights.
    fn deposit(&mut self, gas: &mut Gas, dem: &Dem) {
        let g = gas.grid.clone();
        let inv_v = 1.0 / g.cell_volume();
        let p = &dem.particles;
        let reacting: Vec<usize> = (0..gas.species.len()).filter(|&s| self.params.k_r[s] != 0.0).collect();
        let mut arrays: Vec<&mut [f64]> = Vec::with_capacity(7 + reacting.len());
        // The scatter zeroes the arrays it adds into (slab by slab).
        arrays.push(gas.eps_next.as_mut_slice());
        for (kc, fc) in gas.drag_coef.iter_mut().zip(gas.force.iter_mut()) {
            arrays.push(kc.as_mut_slice());
            arrays.push(fc.as_mut_slice());
        }
        // (The other species' sink coefficients and every explicit sink
        // rate stay at the zero set by `Coupling::new`.)
        for (s, sp) in gas.species.iter_mut().enumerate() {
            if self.params.k_r[s] != 0.0 {
                arrays.push(sp.sink_coef.as_mut_slice());
            }
        }
        let (ws, kd, vd, alpha) = (&self.weights, &self.k_drag, &self.v_dep, &self.alpha);
        self.slabs.scatter_fresh(&mut arrays, |i, out| {
            let w = &ws.row(i);
            let k = kd[i] * inv_v;
            let v = vd[i];
            // A particle at rest (frozen ones) adds only signed zeros to
            // the explicit force, which leave its sums as they are (a sum
            // from +0.0 is never -0.0): its visits write the drag
            // coefficient alone, the same bits.
            let still = v[0] == 0.0 && v[1] == 0.0 && v[2] == 0.0;
            // Written out per component (not a loop over `d`): each visit
            // then knows its component at compile time.
            let component = |d: usize, out: &mut scatter::Writer| {
                if still {
                    let mut sc = Scatter {
                        lanes: out.lanes([1 + 2 * d]),
                        val: |wt| [k * wt],
                    };
                    visit_runs(w, Some(d), &g, &mut sc);
                    return;
                }
                let kv = k * v[d];
                let mut sc = Scatter {
                    lanes: out.lanes([1 + 2 * d, 2 + 2 * d]),
                    val: |wt| [k * wt, kv * wt],
                };
                visit_runs(w, Some(d), &g, &mut sc);
            };
            component(0, out);
            component(1, out);
            component(2, out);
            let vp = 4.0 / 3.0 * PI * p.radius[i].powi(3);
            let al0 = reacting.first().map_or(0.0, |&s| alpha[s][i] * inv_v);
            if al0 != 0.0 {
                let mut sc = Scatter {
                    lanes: out.lanes([0, 7]),
                    val: |wt| [vp * wt * inv_v, al0 * wt],
                };
                visit_runs(w, None, &g, &mut sc);
            } else {
                let mut sc = Scatter {
                    lanes: out.lanes([0]),
                    val: |wt| [vp * wt * inv_v],
                };
                visit_runs(w, None, &g, &mut sc);
            }
            for (q, &s) in reacting.iter().enumerate().skip(1) {
                let al = alpha[s][i] * inv_v;
                if al != 0.0 {
                    let mut sc = Scatter {
                        lanes: out.lanes([7 + q]),
                        val: |wt| [al * wt],
                    };
                    visit_runs(w, None, &g, &mut sc);
                }
            }
        });
        self.floor_voidage(gas, dem);
    }

    /// Stage 3: fluid forces on the particles from the new gas state (into
    /// `dem.external_force`), species consumed per particle, and the budgets.
    pub fn forces(&mut self, gas: &Gas, dem: &mut Dem) {
        let g = &gas.grid;
        let periodic = gas.bc.periodic;
        let dt = gas.params.dt;
        let n = dem.particles.len();
        let p = &dem.particles;
        let pr = &gas.p;
        let ws = &self.weights;
        let (kd, vd) = (&self.k_drag, &self.v_dep);
        // The cell-centred pressure gradient, the mean of the two face
        // gradients of the gas (zero on faces without an unknown), once per
        // cell: the particles interpolate it.
        let t = std::time::Instant::now();
        self.grad_p.resize(g.len(), [0.0; 4]);
        // The first species' mass fraction rides in the fourth slot (zero
        // without species).
        let w_first = gas.species.first().map(|sp| &sp.w[..]);
        {
            // Plane by plane in parallel (each plane's cells are its own),
            // a row of cells at a time: the face tests are per row along y
            // and z, and along x only the end cells differ.
            let plane = g.plane();
            let ng = crate::grid::NG as isize;
            let (n, h) = (g.n.map(|v| v as isize), g.h);
            let n0 = g.n[0];
            self.grad_p.par_chunks_mut(plane).enumerate().for_each(|(kk, out)| {
                let k = kk as isize - ng;
                if k < 0 || k >= n[2] {
                    return;
                }
                let base = kk * plane;
                let (sy, sz) = (g.stride(1), g.stride(2));
                // Whether the low and high faces of a cell carry an
                // unknown along y (per row) and z (per plane).
                let z_ok = (periodic[2] || k >= 1, periodic[2] || k + 1 < n[2]);
                for j in 0..n[1] {
                    let y_ok = (periodic[1] || j >= 1, periodic[1] || j + 1 < n[1]);
                    let row = g.idx(0, j, k);
                    let l = row - base;
                    let o = &mut out[l..l + n0];
                    half_sums(o, 1, pr, row, sy, h[1], y_ok);
                    half_sums(o, 2, pr, row, sz, h[2], z_ok);
                    if n0 == 1 {
                        half_sums(o, 0, pr, row, 1, h[0], (periodic[0], periodic[0]));
                    } else {
                        half_sums(&mut o[..1], 0, pr, row, 1, h[0], (periodic[0], true));
                        half_sums(&mut o[1..n0 - 1], 0, pr, row + 1, 1, h[0], (true, true));
                        half_sums(&mut o[n0 - 1..], 0, pr, row + n0 - 1, 1, h[0], (true, periodic[0]));
                    }
                    match w_first {
                        Some(w) => o.iter_mut().zip(&w[row..row + n0]).for_each(|(o, w)| o[3] = *w),
                        None => o.iter_mut().for_each(|o| o[3] = 0.0),
                    }
                }
            });
        }
        self.timers.add("coupling.grad_p", t.elapsed());
        let t = std::time::Instant::now();
        let gc = &self.grad_p[..];
        // The first species' mass fraction and the voidage are gathered with
        // the gradient: one visit of the cell weights for all five (six).
        let eps_new = &gas.eps; // after the step, eps holds eps^{n+1}
        let ltw = self.params.linear_to_wall;
        if dem.fluid_samples.len() != n {
            dem.fluid_samples.resize(n, crate::dem::FluidSample::NONE);
        }
        if dem.external_force.len() != n {
            dem.external_force.resize(n, Vec3::zeros());
        }
        // The second species' mass fraction too, where there is one (a
        // separate field: the same sums as its own visit, one visit fewer).
        macro_rules! gathers {
            ($fields:expr) => {
                self.f_drag
                    .par_iter_mut()
                    .zip(self.f_pressure.par_iter_mut().zip(self.u_p.par_iter_mut()))
                    .zip(self.w_gathered.par_iter_mut().zip(dem.fluid_samples.par_iter_mut()))
                    .zip(dem.external_force.par_iter_mut())
                    .enumerate()
                    .for_each(|(i, (((fd, (fp, up)), (wg, fs)), fe))| {
                        let w = &ws.row(i);
                        let ug = Self::gas_u_at(ltw, gas, w, p.x[i]);
                        *fd = kd[i] * (ug - vd[i]);
                        *up = ug;
                        let mut gv = PackedGather::new(gc, $fields);
                        visit_runs(w, None, g, &mut gv);
                        // Without species the fourth slot is zero, not stored.
                        if w_first.is_some() {
                            wg[0] = gv.s4[3];
                        }
                        if let Some(&w1) = gv.rest.s.get(1) {
                            wg[1] = w1;
                        }
                        *fs = crate::dem::FluidSample {
                            eps: gv.rest.s[0],
                            u: ug,
                        };
                        let grad = Vec3::new(gv.s4[0], gv.s4[1], gv.s4[2]);
                        let vp = 4.0 / 3.0 * PI * p.radius[i].powi(3);
                        *fp = -vp * grad;
                        // The explicit drag's external force (the implicit
                        // one's is set below).
                        *fe = *fd + *fp;
                    })
            };
        }
        match gas.species.get(1) {
            Some(sp) => gathers!([&eps_new[..], &sp.w[..]]),
            None => gathers!([&eps_new[..]]),
        }
        self.timers.add("coupling.gathers", t.elapsed());
        let t = std::time::Instant::now();
        if self.params.implicit_particle_drag {
            // The drag acts in the DEM kicks; the external force is the pressure's.
            dem.implicit_drag.resize(n, crate::dem::ImplicitDrag::default());
            for i in 0..n {
                dem.external_force[i] = self.f_pressure[i];
                dem.implicit_drag[i] = crate::dem::ImplicitDrag {
                    rate: self.k_drag[i] * p.inv_mass[i],
                    u: self.u_p[i],
                    impulse: Vec3::zeros(),
                };
            }
        }
        // Species consumed per particle, with the gas's new mass fractions.
        for s in 0..gas.species.len() {
            let w_gas = &gas.species[s].w;
            let k_r = self.params.k_r[s];
            let (al, kmt, wg) = (&self.alpha[s], &self.diag.k_mt[s], &self.w_gathered);
            self.diag.w_p[s]
                .par_iter_mut()
                .zip(self.diag.consumed[s].par_iter_mut())
                .enumerate()
                .for_each(|(i, (wp, cons))| {
                    let wi = if s < 2 {
                        wg[i][s]
                    } else {
                        Self::interp(g, &ws.row(i), None, w_gas)
                    };
                    let d = 2.0 * p.radius[i];
                    let av = 6.0 / d;
                    let kr = if p.active[i] { k_r } else { 0.0 };
                    *wp = av * kmt[i] * wi / (av * kmt[i] + kr);
                    *cons = al[i] * wi * dt;
                });
        }
        if self.params.budgets {
            self.budgets(gas);
        }
        self.timers.add("coupling.exchange", t.elapsed());
    }

    /// Both sides of each exchange (sequential sums: deterministic).
    fn budgets(&mut self, gas: &Gas) {
        let g = &gas.grid;
        let dt = gas.params.dt;
        let vol = g.cell_volume();
        let r = &mut self.last;
        r.drag_particles = [0.0; 3];
        r.pressure_particles = [0.0; 3];
        for i in 0..self.f_drag.len() {
            for d in 0..3 {
                r.drag_particles[d] += dt * self.f_drag[i][d];
                r.pressure_particles[d] += dt * self.f_pressure[i][d];
            }
        }
        let en = &gas.eps; // after the step, eps holds eps^{n+1}
        for d in 0..3 {
            let s = g.stride(d);
            let bx = crate::gas::unknown_box(g, gas.bc.periodic, d);
            let (mut dg, mut pg, mut pb) = (0.0, 0.0, 0.0);
            g.for_each_in(&bx, |_, _, _, f| {
                dg += vol * dt * (gas.drag_coef[d][f] * gas.u[d][f] - gas.force[d][f]);
                let grad = (gas.p[f] - gas.p[f - s]) / g.h[d];
                let ef = 0.5 * (en[f - s] + en[f]);
                pg -= vol * dt * ef * grad;
                pb -= vol * dt * grad;
            });
            r.drag_gas[d] = dg;
            r.pressure_gas[d] = pg;
            r.pressure_boundary[d] = pb;
        }
        r.species_particles = self.diag.consumed.iter().map(|c| c.iter().sum()).collect();
        r.species_gas = gas.species.iter().map(|s| s.last_fluxes.consumed).collect();
    }

    /// With the implicit particle drag: the drag the particles received over
    /// the sub-steps becomes `f_drag` (its mean over the gas step) and the
    /// report's `drag_particles`. Frozen particles keep the explicit value
    /// (they do not move, so it is what they take).
    fn implicit_drag_received(&mut self, gas: &Gas, dem: &Dem) {
        let dt = gas.params.dt;
        let p = &dem.particles;
        let slots = self.diag.slots(&p.id);
        for (i, s) in slots.iter().enumerate() {
            if let Some(k) = *s {
                if p.inv_mass[i] > 0.0 {
                    self.f_drag[k] = dem.implicit_drag[i].impulse / dt;
                }
            }
        }
        if self.params.budgets {
            let r = &mut self.last;
            r.drag_particles = [0.0; 3];
            for f in &self.f_drag {
                for d in 0..3 {
                    r.drag_particles[d] += dt * f[d];
                }
            }
        }
    }

    /// One coupled gas step: map, gas, forces, `sub_steps` DEM steps.
    pub fn step(
        &mut self,
        gas: &mut Gas,
        dem: &mut Dem,
        timers: &mut crate::timers::StageTimers,
    ) -> Result<crate::gas::GasStepInfo, crate::simulation::RunError> {
        use crate::simulation::RunError;
        let t0 = std::time::Instant::now();
        self.map(gas, dem).map_err(RunError::Coupling)?;
        timers.add("coupling_map", t0.elapsed());
        let t1 = std::time::Instant::now();
        let info = gas.step().map_err(RunError::Gas)?;
        timers.add("gas", t1.elapsed());
        let t2 = std::time::Instant::now();
        self.forces(gas, dem);
        timers.add("coupling_forces", t2.elapsed());
        for _ in 0..self.params.sub_steps {
            dem.step().map_err(RunError::Dem)?;
        }
        if self.params.implicit_particle_drag {
            self.implicit_drag_received(gas, dem);
        }
        Ok(info)
    }
}

#[cfg(test)]
mod tests {
    use crate::case::Case;
    use crate::simulation::Simulation;

    /// `wall_scaled`: tangential components fall linearly to zero over the
    /// half cell next to a no-slip face, normal ones and faces of an
    /// outflow patch are left alone, and so is everything farther than
    /// half a cell.
    #[test]
    fn wall_scaled_falls_to_zero_at_no_slip_faces_only() {
        use crate::closures::contact::Vec3;
        use crate::grid::{Boundaries, Grid, Patch, PatchKind, Side, SideBc, Wall};
        let g = Grid::new([4, 2, 4], [0.01, 0.002, 0.01], [0.0; 3]); // h = 2.5, 1, 2.5 mm
        let outlet = Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, 0.005],
            hi: [0.002, 0.01],
            kind: PatchKind::Outflow { pressure: 0.0 },
        };
        let bc = Boundaries::new(&g, [SideBc::Wall(Wall::NoSlip); 6], vec![outlet]).unwrap();
        let u = Vec3::new(1.0, 2.0, 3.0);
        // Mid-domain in x and z, y at the cell centre of the low y-cell:
        // s = h_y / 2, no change.
        assert_eq!(super::wall_scaled(&g, &bc, Vec3::new(0.005, 0.0005, 0.004), u), u);
        // A quarter of the y cell from the y_lo wall: x and z halved, y kept.
        let v = super::wall_scaled(&g, &bc, Vec3::new(0.005, 0.00025, 0.004), u);
        assert_eq!(v, Vec3::new(0.5, 2.0, 1.5));
        // 0.625 mm from the x_lo wall (a quarter of h_x) in a wall row, y
        // mid-way (1 mm from both y walls, beyond their half cell): y and z halved.
        let v = super::wall_scaled(&g, &bc, Vec3::new(0.000625, 0.001, 0.004), u);
        assert_eq!(v, Vec3::new(1.0, 1.0, 1.5));
        // The same distance from x_lo, but in the outflow patch's rows.
        let v = super::wall_scaled(&g, &bc, Vec3::new(0.000625, 0.001, 0.008), u);
        assert_eq!(v, u);
    }

    fn scene(particles: &str, extra: &str) -> Simulation {
        let text = format!(
            "[simulation]\nduration = 1e-3\n[particles]\ndt = 5e-6\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n\
             [[particles.init]]\nkind = \"list\"\nfrozen = true\nparticles = [{particles}]\n\
             [gas]\ncells = [4, 4, 4]\nextent = [0.004, 0.004, 0.004]\nrho = 1.2\nmu = 2e-5\ndt = 5e-5\n\
             [coupling]\nsub_steps = 10\n{extra}\n"
        );
        Simulation::new(Case::from_toml(&text, std::path::Path::new(".")).unwrap()).unwrap()
    }

    /// Six beads spread over the 4 mm box, storage order not the sorted one.
    const SPREAD: &str = "{ x = [0.0035, 0.0035, 0.0035], d = 0.4e-3 }, { x = [0.0005, 0.0006, 0.0007], d = 0.4e-3 }, \
        { x = [0.002, 0.0031, 0.0012], d = 0.5e-3 }, { x = [0.0011, 0.0025, 0.0033], d = 0.4e-3 }, \
        { x = [0.0031, 0.0008, 0.0021], d = 0.3e-3 }, { x = [0.0018, 0.0019, 0.0028], d = 0.4e-3 }";

    /// [`SPREAD`] after one coupled step, with a gas velocity that differs
    /// from face to face (m/s) in place of the solved one, sampled by a
    /// forces stage.
    fn sampled() -> Simulation {
        let mut sim = scene(SPREAD, "");
        sim.step().unwrap();
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        for d in 0..3 {
            for (c, u) in gas.u[d].iter_mut().enumerate() {
                *u = 0.1 * (d + 1) as f64 + 0.01 * (c % 13) as f64;
            }
        }
        cp.forces(gas, dem);
        sim
    }

    /// The closures of a gas step read the gas each particle saw at the last
    /// forces stage (its fluid sample): where the particles have not moved
    /// since, that is bit for bit what the map interpolates without one,
    /// and a changed sample changes that particle's closures alone.
    #[test]
    fn closures_read_the_fluid_sample() {
        let mut sim = sampled();
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        assert!(dem.fluid_samples.len() == 6 && dem.fluid_samples.iter().all(|s| s.is_set()));
        cp.map(gas, dem).unwrap();
        let (k1, re1, eps1) = (cp.k_drag.clone(), cp.diag.re.clone(), cp.diag.eps.clone());
        assert!(re1.iter().all(|&r| r > 0.0), "{re1:?}");
        dem.fluid_samples.iter_mut().for_each(|s| *s = crate::dem::FluidSample::NONE);
        cp.map(gas, dem).unwrap();
        assert_eq!((&k1, &re1, &eps1), (&cp.k_drag, &cp.diag.re, &cp.diag.eps));
        cp.forces(gas, dem);
        dem.fluid_samples[2].u[2] += 1.0;
        cp.map(gas, dem).unwrap();
        for (i, (now, was)) in cp.diag.re.iter().zip(&re1).enumerate() {
            assert_eq!(now != was, i == 2, "particle {i}: Re {now} against {was}");
        }
    }

    /// Beads at rest deposit their drag coefficient and no explicit force:
    /// the force arrays stay +0.0 to the bit (what adding their zero
    /// products would leave), the drag coefficients do not.
    #[test]
    fn beads_at_rest_deposit_no_explicit_force() {
        let mut sim = scene(SPREAD, "");
        sim.step().unwrap();
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        cp.map(gas, dem).unwrap();
        for d in 0..3 {
            assert!(gas.force[d].iter().all(|f| f.to_bits() == 0), "component {d}");
            assert!(gas.drag_coef[d].iter().any(|&k| k > 0.0), "component {d}");
        }
    }

    /// A species with the diffusivity of an earlier one gets that one's
    /// Sh and k_mt bit for bit (copied, not recomputed) and its own sink;
    /// another diffusivity its own Sh. The second species' mass fraction at
    /// the particles (gathered with the pressure gradient) is the one an own
    /// visit interpolates, bit for bit, and so is the third's.
    #[test]
    fn species_closures_and_mass_fractions() {
        let species = "[[gas.species]]\nname = \"a\"\nd_ab = 1.6e-5\ninitial = 0.9\n\
            [[gas.species]]\nname = \"b\"\nd_ab = 1.6e-5\ninitial = 0.5\n\
            [[gas.species]]\nname = \"c\"\nd_ab = 2.1e-5\ninitial = 0.3\n\
            [[coupling.reactions]]\nspecies = \"a\"\nk_r = 100.0\n\
            [[coupling.reactions]]\nspecies = \"b\"\nk_r = 30.0\n";
        let mut sim = scene(SPREAD, species);
        sim.step().unwrap();
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        // A gas velocity (Re_p well above zero, where Sh depends on Sc) and
        // mass fractions that differ from cell to cell.
        for d in 0..3 {
            for (c, u) in gas.u[d].iter_mut().enumerate() {
                *u = 0.5 * (d + 1) as f64 + 0.01 * (c % 13) as f64;
            }
        }
        for (s, sp) in gas.species.iter_mut().enumerate() {
            for (c, w) in sp.w.iter_mut().enumerate() {
                *w = 0.1 + 0.05 * s as f64 + 0.003 * (c % 17) as f64;
            }
        }
        cp.forces(gas, dem);
        cp.map(gas, dem).unwrap();
        let dg = &cp.diag;
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&dg.sh[1]), bits(&dg.sh[0]));
        assert_eq!(bits(&dg.k_mt[1]), bits(&dg.k_mt[0]));
        assert!(dg.sh[2].iter().zip(&dg.sh[0]).all(|(c, a)| c != a), "{:?} {:?}", dg.sh[2], dg.sh[0]);
        // The sinks: alpha = rho pi d^2 k_eff, k_eff from each species' k_r.
        let rho = gas.params.rho;
        for i in 0..dem.particles.len() {
            let d = 2.0 * dem.particles.radius[i];
            for (s, kr) in [(0, 100.0), (1, 30.0), (2, 0.0)] {
                let k = dg.k_mt[s][i];
                let want = if kr > 0.0 {
                    rho * std::f64::consts::PI * d * d * (kr * k / (6.0 / d * k + kr))
                } else {
                    0.0
                };
                assert_eq!(cp.alpha[s][i].to_bits(), want.to_bits(), "species {s}, particle {i}");
            }
        }
        cp.forces(gas, dem);
        let dt = gas.params.dt;
        for s in 0..3 {
            for i in 0..dem.particles.len() {
                let wi = super::Coupling::interp(&gas.grid, &cp.weights.row(i), None, &gas.species[s].w);
                assert_eq!(
                    cp.diag.consumed[s][i].to_bits(),
                    (cp.alpha[s][i] * wi * dt).to_bits(),
                    "species {s}, particle {i}"
                );
            }
        }
    }

    /// Per row its volumes `(i, j, k)` and weight bits, each field kind in turn.
    type RowBits = Vec<(usize, Vec<(isize, isize, isize, u64)>)>;

    /// Every row's weights, as bits, and what the map deposited.
    fn mapped(sim: &Simulation) -> (RowBits, Vec<u64>) {
        let (cp, gas) = (sim.coupling.as_ref().unwrap(), sim.gas.as_ref().unwrap());
        let rows = (0..cp.weights.len())
            .map(|i| {
                let mut v = Vec::new();
                for comp in [None, Some(0), Some(1), Some(2)] {
                    super::kernel::for_each_weight(cp.weights.row(i).axes(comp), |a, b, c, w| v.push((a, b, c, w.to_bits())));
                }
                (i, v)
            })
            .collect();
        let mut dep: Vec<u64> = gas.eps_next.iter().map(|v| v.to_bits()).collect();
        for d in 0..3 {
            dep.extend(gas.drag_coef[d].iter().chain(gas.force[d].iter()).map(|v| v.to_bits()));
        }
        (rows, dep)
    }

    /// Frozen particles keep their weights from step to step, and what is
    /// kept is bit for bit what the map computes anew (rows and deposits),
    /// also after a removal and a sort have moved particles to other rows;
    /// a moving particle's row is computed every step.
    #[test]
    fn frozen_rows_keep_their_weights_bit_for_bit() {
        let mut sim = scene(SPREAD, "");
        sim.dem.as_mut().unwrap().add_particle(crate::dem::particles::NewParticle {
            x: crate::closures::contact::Vec3::new(0.0021, 0.0022, 0.0015),
            v: crate::closures::contact::Vec3::new(0.3, -0.2, 0.5),
            w: crate::closures::contact::Vec3::zeros(),
            radius: 0.2e-3,
            density: 2500.0,
            material: 0,
            frozen: false,
            active: true,
            id: None,
        });
        let check = |sim: &mut Simulation, kept: usize| {
            let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
            cp.map(gas, dem).unwrap();
            assert_eq!(cp.weights_kept, kept, "rows kept");
            let with = mapped(sim);
            let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
            cp.forget_weights();
            cp.map(gas, dem).unwrap();
            assert_eq!(cp.weights_kept, 0);
            assert!(with == mapped(sim), "kept weights or deposits differ from computed ones");
        };
        for _ in 0..3 {
            sim.step().unwrap();
        }
        // Rows 0-3 are a batch of frozen beads; 4-6 hold the moving one.
        check(&mut sim, 4);
        let dem = sim.dem.as_mut().unwrap();
        dem.remove_particle(1);
        dem.sort_particles();
        // The first map after: rows that hold other particles are computed.
        {
            let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
            cp.map(gas, dem).unwrap();
        }
        sim.step().unwrap();
        // Kept: the batches of four rows (the last one shorter) that hold
        // frozen beads alone.
        let p = &sim.dem.as_ref().unwrap().particles;
        let frozen: Vec<bool> = (0..p.len()).map(|i| p.is_frozen(i)).collect();
        let kept: usize = frozen
            .chunks(super::kernel::LANES)
            .filter(|b| b.iter().all(|&f| f))
            .map(|b| b.len())
            .sum();
        assert!(kept > 0 && kept < 6, "a batch with the moving bead and one without: {frozen:?}");
        check(&mut sim, kept);
    }

    /// The samples stay with their particles through a sort, a removal and
    /// an insertion; the inserted particle has none.
    #[test]
    fn fluid_samples_follow_their_particles() {
        let mut sim = sampled();
        let dem = sim.dem.as_mut().unwrap();
        let before: std::collections::HashMap<u64, crate::dem::FluidSample> =
            dem.particles.id.iter().copied().zip(dem.fluid_samples.iter().copied()).collect();
        let removed = dem.particles.id[1];
        dem.remove_particle(1);
        let new = dem.add_particle(crate::dem::particles::NewParticle {
            x: crate::closures::contact::Vec3::new(0.001, 0.003, 0.001),
            v: crate::closures::contact::Vec3::zeros(),
            w: crate::closures::contact::Vec3::zeros(),
            radius: 0.2e-3,
            density: 2500.0,
            material: 0,
            frozen: true,
            active: true,
            id: None,
        });
        let new_id = dem.particles.id[new];
        let order: Vec<u64> = dem.particles.id.clone();
        dem.sort_particles();
        assert_ne!(order, dem.particles.id, "the sort reorders the store");
        assert_eq!(dem.fluid_samples.len(), dem.particles.len());
        for (i, id) in dem.particles.id.iter().enumerate() {
            assert_ne!(*id, removed);
            if *id == new_id {
                assert!(!dem.fluid_samples[i].is_set());
            } else {
                assert_eq!(dem.fluid_samples[i], before[id], "particle {id}");
            }
        }
    }

    /// Eight 0.9 mm particles packed into one 1 mm cell with the centroid
    /// method: the floor acts, and the warning names the cell and the time.
    #[test]
    fn voidage_floor_warns_with_cell_and_time() {
        let mut ps = String::new();
        for k in 0..2 {
            for j in 0..2 {
                for i in 0..2 {
                    ps += &format!(
                        "{{ x = [{}, {}, {}], d = 0.45e-3 }},",
                        1.25e-3 + 0.5e-3 * i as f64,
                        1.25e-3 + 0.5e-3 * j as f64,
                        2.25e-3 + 0.5e-3 * k as f64
                    );
                }
            }
        }
        // Eight 0.45 mm particles in a 1 mm cell: phi = 8 (pi/6) 0.45^3 = 0.38.
        let sim = scene(&ps, "method = \"centroid\"\nvoidage_floor = 0.7");
        let c = sim.coupling.as_ref().unwrap();
        assert_eq!(c.last.floored_cells, 1);
        let w = &c.warnings[0];
        assert!(w.contains("cell [1, 1, 2]") && w.contains("t = 0"), "{w}");
        let gas = sim.gas.as_ref().unwrap();
        assert_eq!(gas.eps[gas.grid.idx(1, 1, 2)], 0.7);
        // The volume before the floor is still the particles' (the report says so).
        assert!((c.last.deposited_volume - c.last.particle_volume).abs() < 1e-15 * c.last.particle_volume.max(1e-30) + 1e-22);
    }

    /// The summary lists the time of every pass of the coupling, and they
    /// add up to no more than the two coupling stages they are parts of.
    #[test]
    fn summary_lists_the_coupling_passes() {
        let mut sim = scene("{ x = [0.002, 0.002, 0.002], d = 0.4e-3 }", "");
        for _ in 0..3 {
            sim.step().unwrap();
        }
        let s = sim.summary(0.0);
        let names: Vec<&str> = s.coupling_stages.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "coupling.weights",
                "coupling.closures",
                "coupling.deposit",
                "coupling.grad_p",
                "coupling.gathers",
                "coupling.exchange"
            ]
        );
        let parts: f64 = s.coupling_stages.iter().map(|(_, t)| t).sum();
        let whole: f64 = s.stages.iter().filter(|(n, _)| n.starts_with("coupling_")).map(|(_, t)| t).sum();
        assert!(parts > 0.0 && parts <= whole, "passes {parts} s, stages {whole} s");
    }

    /// [`SPREAD`] with the self-induced correction (and budgets), after the
    /// map of a gas step whose fluid samples hold the varied gas velocity of
    /// [`sampled`].
    fn corrected(extra: &str) -> Simulation {
        let mut sim = scene(SPREAD, &format!("budgets = true\n{extra}"));
        sim.step().unwrap();
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        for d in 0..3 {
            for (c, u) in gas.u[d].iter_mut().enumerate() {
                *u = 0.1 * (d + 1) as f64 + 0.01 * (c % 13) as f64;
            }
        }
        cp.forces(gas, dem);
        cp.map(gas, dem).unwrap();
        sim
    }

    /// With the self-induced correction the drag coefficient is the law's,
    /// at the undisturbed `Re = Re_seen / (1 - x)`, over `1 - x`; without it
    /// `x` is zero; either way the gas loses the momentum the particles gain.
    #[test]
    fn self_induced_correction_raises_the_drag_and_conserves() {
        use crate::closures::drag::{DragInput, DragLaw};
        let plain = corrected("");
        let mut corr = corrected("self_induced_correction = true\n");
        let (p, c) = (plain.coupling.as_ref().unwrap(), corr.coupling.as_ref().unwrap());
        let mu = plain.gas.as_ref().unwrap().params.mu;
        let d = |i: usize| 2.0 * plain.dem.as_ref().unwrap().particles.radius[i];
        assert!(p.self_induced_x.iter().all(|&x| x == 0.0));
        for i in 0..6 {
            let x = c.self_induced_x[i];
            assert!(x > 0.05 && x < super::self_induced::MAX_RATIO, "particle {i}: x = {x}");
            let re = p.diag.re[i] / (1.0 - x);
            assert!((c.diag.re[i] / re - 1.0).abs() < 1e-6, "{} vs {re}", c.diag.re[i]);
            let eps = c.diag.eps[i];
            let f = crate::closures::drag::Beetstra2007.f(DragInput { eps, re: c.diag.re[i] });
            let k = 3.0 * std::f64::consts::PI * mu * d(i) * eps * f / (1.0 - x);
            assert!((c.k_drag[i] / k - 1.0).abs() < 1e-6, "{} vs {k}", c.k_drag[i]);
            assert!(c.k_drag[i] > p.k_drag[i]);
        }
        // The rest of the gas step: the budgets of the corrected drag.
        let (cp, gas, dem) = (
            corr.coupling.as_mut().unwrap(),
            corr.gas.as_mut().unwrap(),
            corr.dem.as_mut().unwrap(),
        );
        gas.step().unwrap();
        cp.forces(gas, dem);
        let r = &cp.last;
        for e in 0..3 {
            let scale = r.drag_particles.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            assert!(
                (r.drag_particles[e] - r.drag_gas[e]).abs() < 1e-12 * scale,
                "component {e}: {} vs {}",
                r.drag_particles[e],
                r.drag_gas[e]
            );
        }
    }

    /// The Stokes fraction `cfddem check` prints: the largest bead's, on
    /// or off, and the same as the correction's own.
    #[test]
    fn stokes_self_induced_fraction_is_the_largest_beads() {
        for extra in ["", "self_induced_correction = true\n"] {
            let sim = scene(SPREAD, extra);
            let (c, g, d) = (sim.coupling.as_ref().unwrap(), sim.gas.as_ref().unwrap(), sim.dem.as_ref().unwrap());
            let x = c.stokes_self_induced_fraction(g, d).unwrap();
            // The 0.5 mm bead: a = 0.75 mm on cells of 1 mm.
            let m = super::self_induced::grid_mobility(Some(0.75e-3), g.grid.h, g.params.mu);
            let expect = 3.0 * std::f64::consts::PI * g.params.mu * 0.5e-3 * m[0];
            assert!((x / expect - 1.0).abs() < 1e-4, "{x} vs {expect}");
        }
    }

    /// The correction warns once where it acts in a dense neighbourhood
    /// (a fluid sample of eps = 0.85 for one particle).
    #[test]
    fn self_induced_correction_warns_in_a_dense_neighbourhood() {
        let mut sim = corrected("self_induced_correction = true\n");
        assert!(sim.coupling.as_ref().unwrap().warnings.is_empty());
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        dem.fluid_samples[2].eps = 0.85;
        cp.map(gas, dem).unwrap();
        cp.map(gas, dem).unwrap();
        assert_eq!(cp.warnings.len(), 1, "{:?}", cp.warnings);
        assert!(
            cp.warnings[0].contains("eps_p = 0.8500") && cp.warnings[0].contains("particle 2"),
            "{}",
            cp.warnings[0]
        );
    }

    /// The centroid on cells of 2 to 3 diameters: the particle would lose
    /// more of its slip to itself than the correction accepts.
    #[test]
    fn self_induced_correction_refuses_too_narrow_a_mapping() {
        let text = format!(
            "[simulation]\nduration = 1e-3\n[particles]\ndt = 5e-6\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n\
             [[particles.init]]\nkind = \"list\"\nfrozen = true\nparticles = [{SPREAD}]\n\
             [gas]\ncells = [4, 4, 4]\nextent = [0.004, 0.004, 0.004]\nrho = 1.2\nmu = 2e-5\ndt = 5e-5\n\
             [coupling]\nsub_steps = 10\nmethod = \"centroid\"\nself_induced_correction = true\n"
        );
        let case = Case::from_toml(&text, std::path::Path::new(".")).unwrap();
        let e = Simulation::new(case).err().expect("refused");
        assert_eq!(e.key, "coupling.self_induced_correction");
        assert!(e.message.contains("of its Stokes slip"), "{e}");
    }

    /// A kernel wider than a direction of the domain is refused at set-up.
    #[test]
    fn kernel_wider_than_domain_is_refused() {
        let text = "[simulation]\nduration = 1e-3\n[particles]\ndt = 5e-6\ncontact = { model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }\n\
             [[particles.init]]\nkind = \"list\"\nparticles = [{ x = [0.002, 0.0005, 0.002], d = 0.8e-3 }]\n\
             [gas]\ncells = [4, 1, 4]\nextent = [0.004, 0.001, 0.004]\nrho = 1.2\nmu = 2e-5\ndt = 5e-5\n\
             [coupling]\nsub_steps = 10\nkernel_half_width = 1.5\n";
        let case = Case::from_toml(text, std::path::Path::new(".")).unwrap();
        let e = Simulation::new(case).err().expect("refused");
        assert_eq!(e.key, "coupling.kernel_half_width");
        assert!(e.message.contains("direction y"), "{e}");
    }
}
