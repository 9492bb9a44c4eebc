//! The gas phase: volume-averaged incompressible Navier–Stokes (G1–G2 of
//! MODEL.md) and species mass fractions (G3–G4) on a staggered grid.
//!
//! ## Equations
//! ```text
//! d(eps)/dt + div(eps u) = 0                                       (G1, rho constant)
//! d(eps rho u)/dt + div(eps rho u u) = -eps grad p + div(eps mu (grad u + grad u^T - 2/3 div u I))
//!                                      - K (u) + f + eps rho g     (G2)
//! d(eps rho w)/dt + div(eps rho u w) = div(rho Dbed(eps) grad w) - s_imp w - s_exp   (G3)
//! Dbed(eps) = D_AB (1 - sqrt(1 - eps))                              (G4)
//! ```
//! The interphase momentum exchange `-S_p` is split into a semi-implicit part
//! `-K u` (the drag coefficient `K`, kg m^-3 s^-1, on the diagonal:
//! [`Gas::drag_coef`]) and an explicit force density `f` (N m^-3:
//! [`Gas::force`], e.g. `K v_p` minus nothing else); the coupling stage fills
//! both per face, here tests set them. The species sink is `s_imp w + s_exp`
//! (kg m^-3 s^-1) per cell ([`Species::sink_coef`], [`Species::sink_rate`]).
//!
//! **Density choice**: constant `rho` (incompressible). MODEL.md section 1
//! allows it: the riser's ~2 kPa pressure drop changes the density by ~2 %.
//! Continuity then reads `d(eps)/dt + div(eps u) = 0`.
//!
//! ## One step (from time n to n+1)
//! 1. CFL check on `u^n` (error when above `cfl_max`).
//! 2. Momentum predictor per component: backward Euler, viscous `eps mu grad u`
//!    part, upwind convection and drag implicit (BiCGSTAB); the transposed and
//!    dilatational viscous parts, the pressure gradient `p^n` and the
//!    higher-order convection correction (deferred correction) explicit.
//! 3. Pressure correction: `-div(c grad p') = -(div(eps^{n+1} u*) + (eps^{n+1} - eps^n)/dt)`,
//!    `c = eps_f^2 / (rho eps_f / dt + K)`, solved by PCG preconditioned
//!    with a line-smoothed semi-coarsening multigrid V-cycle
//!    ([`crate::linsolve::Multigrid`]; the plane transform on periodic
//!    grids); `u = u* - (c/eps_f) grad p'`, `p += p'`.
//! 4. Species with the new mass fluxes: backward Euler, implicit upwind
//!    convection, diffusion and sink, deferred correction; clipped to [0, 1]
//!    (the clipped mass is reported in the budget).
//! 5. Budgets on demand ([`GasParams::budgets`]): gas and species mass,
//!    and the momentum on the staggered control volumes (change against
//!    boundary, pressure, gravity and exchange impulses).
//!
//! Time accuracy is first order (backward Euler, incremental projection);
//! space second order with Barton or van Leer in smooth regions.

use crate::grid::{others, Boundaries, FaceBc, Field, Grid, IndexBox, PatchKind, Side, Wall, NG};
use crate::linsolve::{
    self, FaceLaplacian, KrylovWork, PressurePre, PressurePreconditioner, SolverError, SolverInfo, SolverParams, Stencil7, PAR_MIN,
};

pub mod bench_cases;
pub mod budget;
pub mod convection;
mod momentum;
pub mod species;

pub use budget::{GasBudget, MomentumBudget, SpeciesBudget};
pub use convection::{face_value, Scheme};

/// Zehner–Schluender bed diffusivity (G4): `D_AB (1 - sqrt(1 - eps))`, m^2/s.
#[inline]
pub fn dbed_zehner_schluender(d_ab: f64, eps: f64) -> f64 {
    d_ab * (1.0 - (1.0 - eps.clamp(0.0, 1.0)).sqrt())
}

/// Typed parameters of the gas solver.
#[derive(Debug, Clone, PartialEq)]
pub struct GasParams {
    /// Density, kg/m^3 (constant).
    pub rho: f64,
    /// Dynamic viscosity, Pa s.
    pub mu: f64,
    /// Time step, s.
    pub dt: f64,
    /// Gravitational acceleration, m/s^2.
    pub gravity: [f64; 3],
    pub scheme: Scheme,
    /// Largest allowed `dt sum_d |u_d| / h_d` per cell.
    pub cfl_max: f64,
    pub pressure: SolverParams,
    /// Preconditioner of the pressure CG.
    pub pressure_preconditioner: PressurePreconditioner,
    pub momentum: SolverParams,
    pub species: SolverParams,
    /// Compute the budgets every step.
    pub budgets: bool,
}

impl Default for GasParams {
    fn default() -> Self {
        Self {
            rho: 1.2,
            mu: 1.8e-5,
            dt: 5e-5,
            gravity: [0.0; 3],
            scheme: Scheme::Barton,
            cfl_max: 1.0,
            pressure: SolverParams {
                rel_tol: 1e-10,
                abs_tol: 1e-300,
                max_iter: 500,
            },
            pressure_preconditioner: PressurePreconditioner::Multigrid,
            momentum: SolverParams {
                rel_tol: 1e-10,
                abs_tol: 1e-300,
                max_iter: 200,
            },
            species: SolverParams {
                rel_tol: 1e-12,
                abs_tol: 1e-300,
                max_iter: 200,
            },
            budgets: false,
        }
    }
}

/// One species (a mass fraction field).
#[derive(Debug, Clone)]
pub struct Species {
    pub name: String,
    /// Molecular diffusivity in the gas, m^2/s.
    pub d_ab: f64,
    /// Mass fraction (cell field).
    pub w: Field,
    /// Implicit sink coefficient per cell, kg m^-3 s^-1 (sink = coef * w).
    pub sink_coef: Field,
    /// Explicit sink per cell, kg m^-3 s^-1 (negative: a source).
    pub sink_rate: Field,
    /// Boundary fluxes, consumption and clipping of the last step, kg.
    pub last_fluxes: species::SpeciesFluxes,
}

/// A time-limited inflow value of one species: the steps whose midpoint
/// lies in `[start, start + width)` see `value` on the patch, the others `base`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pulse {
    /// Index into the boundaries' patches (an inflow).
    pub patch: usize,
    /// Species index.
    pub species: usize,
    /// s
    pub start: f64,
    /// s
    pub width: f64,
    pub value: f64,
    pub base: f64,
}

/// What a step did.
#[derive(Debug, Clone, Default)]
pub struct GasStepInfo {
    /// Time at the end of the step, s.
    pub time: f64,
    /// CFL number of the velocity at the start of the step.
    pub cfl: f64,
    pub momentum: [SolverInfo; 3],
    pub pressure: SolverInfo,
    pub species: Vec<SolverInfo>,
    /// Present when [`GasParams::budgets`] is set.
    pub budget: Option<GasBudget>,
}

/// What went wrong in a step.
#[derive(Debug, Clone, PartialEq)]
pub enum GasErrorKind {
    Cfl { cfl: f64, limit: f64 },
    Solver(SolverError),
    NonFinite { what: &'static str },
    BadVoidage { value: f64 },
}

/// A gas-step error: the stage, the cell (where one is to blame) and the time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct GasError {
    pub stage: &'static str,
    /// Time at the start of the failed step, s.
    pub time: f64,
    pub step: u64,
    pub cell: Option<[isize; 3]>,
    pub kind: GasErrorKind,
}

impl std::fmt::Display for GasError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "gas step {} at t = {:.6e} s, stage `{}`", self.step, self.time, self.stage)?;
        if let Some(c) = self.cell {
            write!(f, ", cell ({}, {}, {})", c[0], c[1], c[2])?;
        }
        match &self.kind {
            GasErrorKind::Cfl { cfl, limit } => {
                write!(
                    f,
                    ": CFL number {cfl:.3} exceeds the limit {limit} (reduce gas.dt or check the inflow)"
                )
            }
            GasErrorKind::Solver(e) => write!(f, ": {e}"),
            GasErrorKind::NonFinite { what } => write!(f, ": non-finite {what}"),
            GasErrorKind::BadVoidage { value } => write!(f, ": voidage {value} outside (0, 1]"),
        }
    }
}

/// The gas phase state and its solver.
pub struct Gas {
    pub grid: Grid,
    pub bc: Boundaries,
    pub params: GasParams,
    /// Interstitial velocity components on their faces, m/s.
    pub u: [Field; 3],
    /// Pressure (cell field), Pa.
    pub p: Field,
    /// Voidage at the current time level (cell field).
    pub eps: Field,
    /// Voidage at the end of the next step; set it before [`Gas::step`]
    /// (equal to [`Gas::eps`] for a frozen bed). Ghosts are filled by `step`.
    pub eps_next: Field,
    /// Semi-implicit drag coefficient per face and component, kg m^-3 s^-1.
    pub drag_coef: [Field; 3],
    /// Explicit interphase force density on the gas per face, N m^-3.
    pub force: [Field; 3],
    pub species: Vec<Species>,
    /// Time, s.
    pub time: f64,
    pub steps: u64,
    /// Wall time per sub-stage (`gas.momentum`, `gas.pressure`, ...).
    pub timers: crate::timers::StageTimers,
    /// Inflow species pulses.
    pub pulses: Vec<Pulse>,
    // Work space (allocated once).
    vbc: VelocityBc,
    div_u: Field,
    cvf: Field,
    op: Stencil7,
    rhs: Field,
    flux: [Field; 3],
    corr: Field,
    lap: FaceLaplacian,
    pre: PressurePre,
    dp: Field,
    work: KrylovWork,
    ustar: [Field; 3],
    /// The predictor's boundary force per component of the last step, N
    /// (with [`GasParams::budgets`]; see [`momentum::boundary_force`]).
    boundary_force: [f64; 3],
    tsign: TangentialSigns,
}

impl Gas {
    /// A gas at rest (`u = 0`, `p` at the outflow pressure or 0, `eps = 1`),
    /// with the species at the given uniform initial mass fractions.
    pub fn new(grid: Grid, bc: Boundaries, params: GasParams, species: Vec<(String, f64, f64)>) -> Gas {
        let f = grid.field();
        let p0 = bc
            .patches
            .iter()
            .find_map(|p| match p.kind {
                PatchKind::Outflow { pressure } => Some(pressure),
                _ => None,
            })
            .unwrap_or(0.0);
        let species = species
            .into_iter()
            .map(|(name, d_ab, w0)| Species {
                name,
                d_ab,
                w: grid.field_const(w0),
                sink_coef: f.clone(),
                sink_rate: f.clone(),
                last_fluxes: Default::default(),
            })
            .collect();
        let periodic = bc.periodic;
        let tsign = TangentialSigns::new(&grid, &bc);
        Gas {
            u: [f.clone(), f.clone(), f.clone()],
            p: grid.field_const(p0),
            eps: grid.field_const(1.0),
            eps_next: grid.field_const(1.0),
            drag_coef: [f.clone(), f.clone(), f.clone()],
            force: [f.clone(), f.clone(), f.clone()],
            species,
            time: 0.0,
            steps: 0,
            timers: Default::default(),
            pulses: Vec::new(),
            vbc: VelocityBc::new(&grid, &bc, &tsign),
            div_u: f.clone(),
            cvf: f.clone(),
            op: Stencil7::new(&grid),
            rhs: f.clone(),
            flux: [f.clone(), f.clone(), f.clone()],
            corr: f.clone(),
            lap: FaceLaplacian::new(&grid, periodic),
            pre: PressurePre::new(params.pressure_preconditioner, &grid, periodic),
            dp: f.clone(),
            work: KrylovWork::new(&grid),
            ustar: [f.clone(), f.clone(), f],
            boundary_force: [0.0; 3],
            tsign,
            grid,
            bc,
            params,
        }
    }

    /// Set the boundary-face velocities (walls 0, inflow values) and fill
    /// the velocity ghosts. Call after setting [`Gas::u`] by hand.
    pub fn apply_velocity_bc(&mut self) {
        self.vbc.apply(&self.grid, &self.bc, &self.eps_next, &mut self.u);
    }

    /// The CFL number `max_cells dt sum_d max(|u_d|) / h_d` and its cell.
    pub fn cfl(&self) -> (f64, [isize; 3]) {
        let g = &self.grid;
        let dt = self.params.dt;
        // The serial rule (the first cell of the largest value, the last
        // NaN) per z-plane in parallel, then the same rule over the planes
        // in order: the same cell as one serial scan.
        let keep = |best: &mut (f64, [isize; 3]), s: f64, cell: [isize; 3]| {
            if s > best.0 || s.is_nan() {
                *best = (s, cell);
            }
        };
        let plane = |k: isize| {
            let mut best = (0.0, [0isize; 3]);
            for j in 0..g.n[1] as isize {
                let row = g.idx(0, j, k);
                for i in 0..g.n[0] as isize {
                    let c = row + i as usize;
                    let mut s = 0.0;
                    for d in 0..3 {
                        let a = self.u[d][c].abs().max(self.u[d][c + g.stride(d)].abs());
                        s += a * dt / g.h[d];
                    }
                    keep(&mut best, s, [i, j, k]);
                }
            }
            best
        };
        use rayon::prelude::*;
        let planes: Vec<(f64, [isize; 3])> = (0..g.n[2] as isize).into_par_iter().map(plane).collect();
        let mut best = (0.0, [0isize; 3]);
        for (s, cell) in planes {
            keep(&mut best, s, cell);
        }
        best
    }

    /// Transport the species only, in the given velocity field `u` (kept
    /// fixed) and voidage `eps -> eps_next`: a frozen-flow step. The
    /// caller is responsible for `eps_next u` being consistent with continuity.
    pub fn step_species(&mut self) -> Result<Vec<SolverInfo>, GasError> {
        let g = self.grid.clone();
        g.fill_ghosts_mirror(&mut self.eps, self.bc.periodic);
        g.fill_ghosts_mirror(&mut self.eps_next, self.bc.periodic);
        self.vbc.apply(&g, &self.bc, &self.eps_next, &mut self.u);
        flux_eps_u(&g, &self.eps_next, &self.u, &mut self.flux, self.bc.periodic);
        let mut out = Vec::new();
        for s in 0..self.species.len() {
            let i = species::solve(self, &g, s).map_err(|e| self.err("species", None, GasErrorKind::Solver(e)))?;
            out.push(i);
        }
        std::mem::swap(&mut self.eps, &mut self.eps_next);
        self.eps_next.copy_from_slice(&self.eps);
        self.time += self.params.dt;
        self.steps += 1;
        Ok(out)
    }

    fn err(&self, stage: &'static str, cell: Option<[isize; 3]>, kind: GasErrorKind) -> GasError {
        GasError {
            stage,
            time: self.time,
            step: self.steps,
            cell,
            kind,
        }
    }

    /// Advance one time step.
    pub fn step(&mut self) -> Result<GasStepInfo, GasError> {
        let mut info = GasStepInfo::default();
        let g = self.grid.clone();
        let t0 = std::time::Instant::now();
        // 0. Voidage checks and ghosts.
        let bad = {
            use rayon::prelude::*;
            let en = &self.eps_next;
            (0..g.n[2] as isize).into_par_iter().find_map_first(|k| {
                for j in 0..g.n[1] as isize {
                    let row = g.idx(0, j, k);
                    for (i, &e) in en[row..row + g.n[0]].iter().enumerate() {
                        if !(e > 0.0 && e <= 1.0) {
                            return Some(([i as isize, j, k], e));
                        }
                    }
                }
                None
            })
        };
        if let Some((cell, value)) = bad {
            return Err(self.err("voidage", Some(cell), GasErrorKind::BadVoidage { value }));
        }
        g.fill_ghosts_mirror(&mut self.eps, self.bc.periodic);
        g.fill_ghosts_mirror(&mut self.eps_next, self.bc.periodic);
        // 1. CFL.
        self.vbc.apply(&g, &self.bc, &self.eps_next, &mut self.u);
        let (cfl, cell) = self.cfl();
        info.cfl = cfl;
        let within = cfl <= self.params.cfl_max;
        if !within {
            return Err(self.err(
                "cfl",
                Some(cell),
                GasErrorKind::Cfl {
                    cfl,
                    limit: self.params.cfl_max,
                },
            ));
        }
        let budget_before = if self.params.budgets { Some(budget::before(self)) } else { None };
        let t1 = std::time::Instant::now();
        self.timers.add("gas.checks", t1 - t0);
        // 2. Momentum predictor: u* into `ustar` (u^n stays for the explicit terms).
        flux_eps_u(&g, &self.eps, &self.u, &mut self.flux, self.bc.periodic);
        momentum::divergence(&g, &self.u, &mut self.div_u);
        for d in 0..3 {
            self.ustar[d].copy_from_slice(&self.u[d]);
            self.boundary_force[d] = 0.0;
            if g.n[d] == 1 && !self.bc.periodic[d] {
                continue; // no interior face
            }
            let ctx = momentum::Ctx {
                g: &g,
                bc: &self.bc,
                params: &self.params,
                u_old: &self.u,
                p: &self.p,
                eps_old: &self.eps,
                eps_new: &self.eps_next,
                flux: &self.flux,
                drag: &self.drag_coef[d],
                force: &self.force[d],
                div: &self.div_u,
                tsign: &self.tsign,
            };
            let ta = std::time::Instant::now();
            momentum::assemble(&ctx, d, &mut self.op, &mut self.rhs, &mut self.corr, &mut self.cvf);
            self.timers.add("gas.assemble", ta.elapsed());
            let tb = std::time::Instant::now();
            let r = linsolve::bicgstab(&g, &self.op, &self.rhs, &mut self.ustar[d], &self.params.momentum, &mut self.work);
            self.timers.add("gas.momentum.solve", tb.elapsed());
            match r {
                Ok(i) => info.momentum[d] = i,
                Err(e) => return Err(self.err("momentum", None, GasErrorKind::Solver(e))),
            }
            if self.params.budgets {
                self.boundary_force[d] = momentum::boundary_force(&ctx, d, &self.ustar[d]);
            }
        }
        std::mem::swap(&mut self.u, &mut self.ustar);
        outflow_extrapolate(&g, &self.bc, &mut self.u);
        self.vbc.apply(&g, &self.bc, &self.eps_next, &mut self.u);
        let t2 = std::time::Instant::now();
        self.timers.add("gas.momentum", t2 - t1);
        // 3. Pressure correction.
        let pinfo = self.project(&g)?;
        info.pressure = pinfo;
        let t3 = std::time::Instant::now();
        self.timers.add("gas.pressure", t3 - t2);
        // 4. Species (pulses set the inflow values of this step first).
        let mid = self.time + 0.5 * self.params.dt;
        for q in &self.pulses {
            let on = mid >= q.start && mid < q.start + q.width;
            if let PatchKind::Inflow { species, .. } = &mut self.bc.patches[q.patch].kind {
                if let Some(w) = species.get_mut(q.species) {
                    *w = if on { q.value } else { q.base };
                }
            }
        }
        flux_eps_u(&g, &self.eps_next, &self.u, &mut self.flux, self.bc.periodic);
        for s in 0..self.species.len() {
            let r = species::solve(self, &g, s);
            match r {
                Ok(i) => info.species.push(i),
                Err(e) => return Err(self.err("species", None, GasErrorKind::Solver(e))),
            }
        }
        let t4 = std::time::Instant::now();
        self.timers.add("gas.species", t4 - t3);
        // 5. Budgets, advance.
        if let Some(before) = budget_before {
            info.budget = Some(budget::close(self, &before));
        }
        std::mem::swap(&mut self.eps, &mut self.eps_next);
        self.eps_next.copy_from_slice(&self.eps);
        self.time += self.params.dt;
        self.steps += 1;
        info.time = self.time;
        for d in 0..3 {
            if let Some(c) = self.u[d].iter().position(|v| !v.is_finite()) {
                return Err(self.err("momentum", Some(g.ijk(c)), GasErrorKind::NonFinite { what: "velocity" }));
            }
        }
        Ok(info)
    }
}

impl Gas {
    /// Mass flow out through the outflow faces of the last step, kg/s, and
    /// per species the flux-weighted ("cup") mean mass fraction there
    /// (`sum F w / sum F` over the outflow faces, F the outward mass flux;
    /// NaN without outflow). Uses the corrected fluxes of the step.
    pub fn outflow(&self) -> (f64, Vec<f64>) {
        let g = &self.grid;
        let rho = self.params.rho;
        let ns = self.species.len();
        let (mut m, mut ms) = (0.0, vec![0.0; ns]);
        self.bc.for_each_boundary_face(g, |side, face, c, fbc| {
            if let FaceBc::Outflow(_) = fbc {
                let d = side.dir();
                let q = side.outward() * rho * self.flux[d][face] * g.face_area(d);
                m += q;
                for (s, sp) in self.species.iter().enumerate() {
                    ms[s] += q * sp.w[c];
                }
            }
        });
        let cup = ms.iter().map(|v| if m > 0.0 { v / m } else { f64::NAN }).collect();
        (m, cup)
    }
}

/// The unknown faces of velocity component `d`: interior faces along `d`
/// (all `n_d` faces when periodic), all cells across.
pub fn unknown_box(g: &Grid, periodic: [bool; 3], d: usize) -> IndexBox {
    let mut b = g.cell_box();
    if !periodic[d] {
        b.lo[d] = 1;
    }
    b
}

/// The `n` entries of `a` from `o` on.
#[inline(always)]
pub(super) fn sub(n: usize, a: &[f64], o: usize) -> &[f64] {
    &a[o..o + n]
}

/// The entries `qa..qb` of a row of `n` starting at index `ijk` whose index
/// `ie` along `e` lies in `lo ..= hi` (all of them on a periodic axis):
/// along x a middle part of the row, across it all or none (`(0, 0)`).
#[inline(always)]
pub(super) fn plain_range(n: usize, e: usize, ijk: [isize; 3], periodic: bool, lo: isize, hi: isize) -> (usize, usize) {
    if periodic {
        return (0, n);
    }
    let ie = ijk[e];
    if e == 0 {
        let qa = (lo - ie).clamp(0, n as isize);
        let qb = (hi + 1 - ie).clamp(qa, n as isize);
        (qa as usize, qb as usize)
    } else if (lo..=hi).contains(&ie) {
        (0, n)
    } else {
        (0, 0)
    }
}

/// True if index `i` along direction `e` is inside the domain for a field
/// centred on cells (`face = false`) or on `e`-faces (`face = true`).
#[inline]
fn inside(g: &Grid, periodic: [bool; 3], e: usize, i: isize, face: bool) -> bool {
    periodic[e] || (i >= 0 && i < g.n[e] as isize + face as isize)
}

/// The tangential-velocity condition next to side `s` for component `d`
/// at face index `f`: `-1` (reflect: no-slip wall or inflow, zero tangential
/// velocity) or `+1` (copy: free-slip wall or outflow).
fn tangential_sign(g: &Grid, bc: &Boundaries, d: usize, s: Side, f: [isize; 3]) -> f64 {
    let e = s.dir();
    let clampw = |dir: usize, i: isize| -> isize {
        let n = g.n[dir] as isize;
        if bc.periodic[dir] {
            i.rem_euclid(n)
        } else {
            i.clamp(0, n - 1)
        }
    };
    let (a, b) = others(e);
    let mut reflect = false;
    for cand in [f[d] - 1, f[d]] {
        let mut c = f;
        c[d] = cand;
        let ca = clampw(a, c[a]) as usize;
        let cb = clampw(b, c[b]) as usize;
        match bc.face_bc(g, s, ca, cb) {
            FaceBc::Wall(Wall::NoSlip) | FaceBc::Inflow(_) => reflect = true,
            _ => {}
        }
    }
    if reflect {
        -1.0
    } else {
        1.0
    }
}

/// [`tangential_sign`] worked out once for every face position next to
/// every side that is not normal to the component (the momentum assembly
/// asks for it at every boundary face, every step).
#[derive(Debug, Clone)]
pub(crate) struct TangentialSigns {
    /// `[d][side]`: signs over `(f[d], f[b])`, `b` the third direction,
    /// both from `-NG` to `n + NG` (padded face range).
    signs: [[Vec<f64>; 6]; 3],
    m: [usize; 3],
}

impl TangentialSigns {
    fn new(g: &Grid, bc: &Boundaries) -> TangentialSigns {
        let gi = NG as isize;
        let m = [g.n[0] + 2 * NG + 1, g.n[1] + 2 * NG + 1, g.n[2] + 2 * NG + 1];
        let signs = std::array::from_fn(|d| {
            std::array::from_fn(|si| {
                let s = Side::ALL[si];
                let e = s.dir();
                if e == d {
                    return Vec::new();
                }
                let b = 3 - d - e;
                let mut v = vec![0.0; m[d] * m[b]];
                for q in -gi..g.n[b] as isize + gi + 1 {
                    for r in -gi..g.n[d] as isize + gi + 1 {
                        let mut f = [0isize; 3];
                        f[d] = r;
                        f[b] = q;
                        v[(r + gi) as usize + m[d] * (q + gi) as usize] = tangential_sign(g, bc, d, s, f);
                    }
                }
                v
            })
        });
        TangentialSigns { signs, m }
    }

    /// [`tangential_sign`] of component `d` next to side `s` at face `f`.
    #[inline]
    pub(crate) fn get(&self, d: usize, s: Side, f: [isize; 3]) -> f64 {
        let e = s.dir();
        let b = 3 - d - e;
        let gi = NG as isize;
        self.signs[d][s.index()][(f[d] + gi) as usize + self.m[d] * (f[b] + gi) as usize]
    }
}

/// A boundary face with a set normal velocity: face, adjacent cell, the
/// inflow patch (none: a wall), the sign into the domain.
type SetFace = (usize, usize, Option<usize>, f64);

/// Boundary-face normal velocities (walls 0, inflow values), periodic
/// copies and tangential ghosts of all components, as a fixed list of
/// assignments worked out once from the boundary conditions: per component,
/// the boundary-face values, then the periodic copies, then the ghost copies
/// `u[dst] = sign u[src]` in the order they must run.
#[derive(Debug, Clone)]
pub struct VelocityBc {
    periodic: [bool; 3],
    sets: [Vec<SetFace>; 3],
    copies: [Vec<CopyRun>; 3],
}

/// A run of ghost copies `u[dst + t ds] = sign u[src + t ss]`, `t < len`.
#[derive(Debug, Clone, Copy)]
struct CopyRun {
    dst: usize,
    src: usize,
    ds: isize,
    ss: isize,
    len: usize,
    sign: f64,
}

/// The copies `(dst, src, sign)` in their order as runs of constant
/// strides and sign.
fn copy_runs(list: &[(usize, usize, f64)]) -> Vec<CopyRun> {
    let mut runs: Vec<CopyRun> = Vec::new();
    for &(dst, src, sign) in list {
        if let Some(r) = runs.last_mut() {
            let (nd, ns) = (dst as isize, src as isize);
            let end_d = r.dst as isize + r.ds * (r.len as isize - 1);
            let end_s = r.src as isize + r.ss * (r.len as isize - 1);
            if r.sign.to_bits() == sign.to_bits() {
                if r.len == 1 {
                    r.ds = nd - r.dst as isize;
                    r.ss = ns - r.src as isize;
                    r.len = 2;
                    continue;
                }
                if nd - end_d == r.ds && ns - end_s == r.ss {
                    r.len += 1;
                    continue;
                }
            }
        }
        runs.push(CopyRun {
            dst,
            src,
            ds: 0,
            ss: 0,
            len: 1,
            sign,
        });
    }
    runs
}

impl VelocityBc {
    /// The assignments for grid `g` and conditions `bc`, with the
    /// tangential signs `tsign` tabulated from the same `g` and `bc`.
    pub(crate) fn new(g: &Grid, bc: &Boundaries, tsign: &TangentialSigns) -> VelocityBc {
        let mut sets: [Vec<SetFace>; 3] = Default::default();
        let mut copies: [Vec<CopyRun>; 3] = Default::default();
        bc.for_each_boundary_face(g, |s, face, cell, fbc| {
            let d = s.dir();
            match fbc {
                FaceBc::Wall(_) => sets[d].push((face, cell, None, 0.0)),
                FaceBc::Inflow(pi) => sets[d].push((face, cell, Some(pi), -s.outward())),
                FaceBc::Outflow(_) | FaceBc::Periodic => {}
            }
        });
        let gi = NG as isize;
        for (d, cd) in copies.iter_mut().enumerate() {
            // Beyond the boundary faces along d: constant extrapolation.
            // Within each block below no copy reads an entry another copy
            // of the block writes (the destinations are ghosts beyond the
            // sources), so a block's copies may run in any order: rows first,
            // so that they form long runs. The blocks keep their order.
            let mut list = Vec::new();
            if !bc.periodic[d] {
                let n = g.n[d] as isize;
                let (a, b) = others(d);
                for l in 1..=gi {
                    for (dl, sl) in [(-l, 0), (n + l, n)] {
                        for q in -gi..g.n[b] as isize + gi + 1 {
                            for r in -gi..g.n[a] as isize + gi + 1 {
                                let mut lo = [0isize; 3];
                                lo[a] = r;
                                lo[b] = q;
                                let mut src = lo;
                                lo[d] = dl;
                                src[d] = sl;
                                list.push((g.idx(lo[0], lo[1], lo[2]), g.idx(src[0], src[1], src[2]), 1.0));
                            }
                        }
                    }
                }
            }
            for e in 0..3 {
                if e == d || bc.periodic[e] {
                    continue;
                }
                let n = g.n[e] as isize;
                let b = 3 - d - e;
                for s in [Side::ALL[2 * e], Side::ALL[2 * e + 1]] {
                    for l in 0..gi {
                        let (dst, src) = if s.is_hi() {
                            (n + l, (n - 1 - l).max(0))
                        } else {
                            (-1 - l, l.min(n - 1))
                        };
                        // The inner loop along the lower of d and b (memory order).
                        let (inner, outer) = if d < b { (d, b) } else { (b, d) };
                        for q in -gi..g.n[outer] as isize + gi + 1 {
                            for r in -gi..g.n[inner] as isize + gi + 1 {
                                let mut f = [0isize; 3];
                                f[inner] = r;
                                f[outer] = q;
                                let sign = tsign.get(d, s, f);
                                let mut fd = f;
                                fd[e] = dst;
                                let mut fs = f;
                                fs[e] = src;
                                list.push((g.idx(fd[0], fd[1], fd[2]), g.idx(fs[0], fs[1], fs[2]), sign));
                            }
                        }
                    }
                }
            }
            *cd = copy_runs(&list);
        }
        VelocityBc {
            periodic: bc.periodic,
            sets,
            copies,
        }
    }

    /// Apply to all components. Inflow values are read from `bc` (so a
    /// changed inflow velocity takes effect); a superficial inflow velocity
    /// is divided by the voidage `eps` of the cell next to the face.
    pub fn apply(&self, g: &Grid, bc: &Boundaries, eps: &[f64], u: &mut [Field; 3]) {
        for (d, ud) in u.iter_mut().enumerate() {
            for &(f, cell, patch, sign) in &self.sets[d] {
                ud[f] = match patch.map(|pi| &bc.patches[pi].kind) {
                    Some(&PatchKind::Inflow {
                        velocity,
                        superficial: true,
                        ..
                    }) => sign * velocity / eps[cell],
                    Some(&PatchKind::Inflow { velocity, .. }) => sign * velocity,
                    _ => 0.0,
                };
            }
            g.sync_periodic(ud, self.periodic);
            for r in &self.copies[d] {
                if r.ds == 1 && r.ss == 1 && (r.dst + r.len <= r.src || r.src + r.len <= r.dst) {
                    // A run along x between disjoint rows (most of them):
                    // the same copies as slices.
                    let (lo, hi) = ud.split_at_mut(r.dst.max(r.src));
                    let (dst, src) = if r.dst < r.src {
                        (&mut lo[r.dst..r.dst + r.len], &hi[..r.len])
                    } else {
                        (&mut hi[..r.len], &lo[r.src..r.src + r.len])
                    };
                    dst.iter_mut().zip(src).for_each(|(x, y)| *x = r.sign * *y);
                    continue;
                }
                for t in 0..r.len as isize {
                    let (dst, src) = ((r.dst as isize + t * r.ds) as usize, (r.src as isize + t * r.ss) as usize);
                    ud[dst] = r.sign * ud[src];
                }
            }
        }
    }
}

/// Face fluxes `eps_f u` (m/s) of all components, `eps_f` the mean of the
/// two cells; periodic ghosts copied.
pub fn flux_eps_u(g: &Grid, eps: &[f64], u: &[Field; 3], flux: &mut [Field; 3], periodic: [bool; 3]) {
    for d in 0..3 {
        let s = g.stride(d);
        let mut b = g.cell_box();
        b.hi[d] += 1;
        let fd = &mut flux[d];
        let ud = &u[d];
        g.par_rows(&b, crate::linsolve::PAR_MIN, [&mut **fd], |f0, [fd], _: &mut [f64; 0]| {
            for (i, v) in fd.iter_mut().enumerate() {
                let f = f0 + i;
                *v = 0.5 * (eps[f - s] + eps[f]) * ud[f];
            }
        });
        g.sync_periodic(fd, periodic);
    }
}

/// Outflow faces: zero normal gradient of the normal velocity.
fn outflow_extrapolate(g: &Grid, bc: &Boundaries, u: &mut [Field; 3]) {
    bc.for_each_boundary_face(g, |s, face, _cell, fbc| {
        if let FaceBc::Outflow(_) = fbc {
            let d = s.dir();
            let inner = if s.is_hi() { face - g.stride(d) } else { face + g.stride(d) };
            u[d][face] = u[d][inner];
        }
    });
}

impl Gas {
    /// Pressure correction: solve for `p'`, correct `u` and `p`.
    fn project(&mut self, g: &Grid) -> Result<SolverInfo, GasError> {
        let rho = self.params.rho;
        let dt = self.params.dt;
        let periodic = self.bc.periodic;
        let en = &self.eps_next;
        // Face coefficients c/h^2 and d_f = eps_f / (rho eps_f / dt + K).
        for d in 0..3 {
            let s = g.stride(d);
            let inv_h2 = 1.0 / (g.h[d] * g.h[d]);
            let coef = &mut self.lap.coef[d];
            coef.iter_mut().for_each(|v| *v = 0.0);
            let bx = unknown_box(g, periodic, d);
            let drag = &self.drag_coef[d];
            g.par_rows(&bx, PAR_MIN, [&mut **coef], |f0, [coef], _: &mut [f64; 0]| {
                let n = coef.len();
                let (em, ep, dr) = (&en[f0 - s..f0 - s + n], &en[f0..f0 + n], &drag[f0..f0 + n]);
                for i in 0..n {
                    let ef = 0.5 * (em[i] + ep[i]);
                    coef[i] = ef * ef / (rho * ef / dt + dr[i]) * inv_h2;
                }
            });
            g.sync_periodic(coef, periodic);
        }
        for v in self.lap.bface.iter_mut() {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        {
            let lap = &mut self.lap;
            let drag = &self.drag_coef;
            self.bc.for_each_boundary_face(g, |s, face, cell, fbc| {
                if let FaceBc::Outflow(_) = fbc {
                    let d = s.dir();
                    let ef = en[cell];
                    let c = ef * ef / (rho * ef / dt + drag[d][face]);
                    let [i, j, k] = g.ijk(cell);
                    let ijk = [i, j, k];
                    let (a, b) = others(d);
                    lap.bface[s.index()][ijk[a] as usize + g.n[a] * ijk[b] as usize] = 2.0 * c / (g.h[d] * g.h[d]);
                }
            });
        }
        self.lap.finish(g);
        let tu = std::time::Instant::now();
        self.pre.update(g, &self.lap);
        self.timers.add("gas.pressure.precond_update", tu.elapsed());
        // Right-hand side: -(div(eps u*) + d eps / dt).
        let eo = &self.eps;
        let u = &self.u;
        let rhs = &mut self.rhs;
        let (sx, sy, sz) = (g.stride(0), g.stride(1), g.stride(2));
        let ef = |c: usize, s: usize| 0.5 * (en[c - s] + en[c]);
        let h = g.h;
        g.par_rows(&g.cell_box(), PAR_MIN, [&mut **rhs], |c0, [rhs], _: &mut [f64; 0]| {
            for (i, r) in rhs.iter_mut().enumerate() {
                let c = c0 + i;
                let div = (ef(c + sx, sx) * u[0][c + sx] - ef(c, sx) * u[0][c]) / h[0]
                    + (ef(c + sy, sy) * u[1][c + sy] - ef(c, sy) * u[1][c]) / h[1]
                    + (ef(c + sz, sz) * u[2][c + sz] - ef(c, sz) * u[2][c]) / h[2];
                *r = -(div + (en[c] - eo[c]) / dt);
            }
        });
        self.dp.iter_mut().for_each(|v| *v = 0.0);
        let ts = std::time::Instant::now();
        let info = linsolve::pcg(
            g,
            &self.lap,
            &mut self.pre,
            &mut self.rhs,
            &mut self.dp,
            &self.params.pressure,
            &mut self.work,
        )
        .map_err(|e| self.err("pressure", None, GasErrorKind::Solver(e)))?;
        self.timers.add("gas.pressure.solve", ts.elapsed());
        g.sync_periodic(&mut self.dp, periodic);
        // Correct the velocities and the pressure.
        let dp = &self.dp;
        for d in 0..3 {
            let s = g.stride(d);
            let bx = unknown_box(g, periodic, d);
            let h = g.h[d];
            let drag = &self.drag_coef[d];
            let ud = &mut self.u[d];
            g.par_rows(&bx, PAR_MIN, [&mut **ud], |f0, [ud], _: &mut [f64; 0]| {
                for (i, u) in ud.iter_mut().enumerate() {
                    let f = f0 + i;
                    let ef = 0.5 * (en[f - s] + en[f]);
                    *u -= ef / (rho * ef / dt + drag[f]) * (dp[f] - dp[f - s]) / h;
                }
            });
        }
        {
            let u = &mut self.u;
            let drag = &self.drag_coef;
            self.bc.for_each_boundary_face(g, |s, face, cell, fbc| {
                if let FaceBc::Outflow(_) = fbc {
                    let d = s.dir();
                    let ef = en[cell];
                    let df = ef / (rho * ef / dt + drag[d][face]);
                    // p' = 0 on the face, half a cell from the centre.
                    u[d][face] -= df * (-s.outward()) * 2.0 * dp[cell] / g.h[d];
                }
            });
        }
        let p = &mut self.p;
        g.par_rows(&g.cell_box(), PAR_MIN, [&mut **p], |c0, [p], _: &mut [f64; 0]| {
            for (pc, d) in p.iter_mut().zip(&dp[c0..]) {
                *pc += d;
            }
        });
        g.sync_periodic(p, periodic);
        self.vbc.apply(g, &self.bc, &self.eps_next, &mut self.u);
        Ok(info)
    }
}
