//! Gas-phase stability limits and work–precision charts (issue 7), cases
//! in `verification/stability/`.
//!
//! ## Convective CFL (`stability_gas_cfl`)
//! Both transport equations (momentum predictor, species) are backward
//! Euler with first-order upwind convection in the matrix and the
//! higher-order part `F (phi_HO - phi_UW)` explicit, from the old level
//! (deferred correction, [`crate::gas::convection`]). For 1D advection at
//! `c = u dt / h` and a Fourier mode `w_j = G^n e^{i j theta}` the scheme
//! reads `G (1 + c z) = 1 - c L(theta) z`, `z = 1 - e^{-i theta}`, where the
//! face correction `phi_f - C = L(theta) w_j` is that of the scheme's
//! linear regime: upwind `L = 0`, Barton's two branches LUD
//! (`(C - U)/2`: `L = z/2`) and central (`(D - C)/2`:
//! `L = (e^{i theta} - 1)/2`), van Leer linearised about `r = 1`
//! (`psi(r) ~ (1 + r)/2`, Fromm: `(D - U)/4`, `L = i sin(theta)/2`). The
//! check evaluates `max_theta |G|` numerically for `c` from 0.01 to 1000:
//! it never exceeds 1 (LUD and Fromm strictly below 1 away from
//! `theta = 0`; the central branch is neutral at `theta = pi`, where the
//! limiter reverts to upwind because every cell is an extremum). The
//! linear theory therefore has **no convective CFL limit** for any scheme.
//!
//! What does fail, and where theory puts it, is **boundedness** of the
//! limited schemes (no new extrema): with `phi_f - C = psi(r) (D - C) / 2`
//! and `K = sup_r psi(r) / r` (computed here from [`face_value`](crate::gas::convection::face_value) itself:
//! 2 for van Leer, 1 for Barton, whose face value never exceeds LUD), the
//! explicit part `w_j - c (corr_{j+1/2} - corr_{j-1/2})` keeps
//! `w_j - c K/2 (w_j - w_{j-1}) >= min` for `c <= 2 / K`, and the implicit
//! upwind solve is a weighted mean of its right-hand side; so `c_b = 2/K`
//! is a sufficient bound: 1 for van Leer, 2 for Barton. The check bisects
//! the CFL where a square wave first overshoots.
//!
//! Runs, all with the guard bypassed (`params.cfl_max` set to infinity
//! after construction):
//! - species: periodic 1D advection (64 cells, frozen `u = 1 m/s`,
//!   `D_AB = 0`) of a square wave (0.25 / 0.75) and of a sine, both with a
//!   1e-6 random seed in every cell (so every mode starts non-zero; without
//!   it the exact square wave makes the species BiCGSTAB break down, rho = 0
//!   at its second iteration);
//! - momentum: the inviscid 2D Taylor–Green vortex (periodic, with the
//!   pressure projection and the nonlinear lagged-flux convection), CFL
//!   `max dt sum_d |u_d| / h_d` as [`Gas::cfl`] reports it.
//!
//! **Definitions.** A run is *unstable* when its energy (species: the sum
//! of `(w - mean)^2`; momentum: the kinetic energy) in the last half of the
//! run exceeds the largest value of its first quarter by more than 1 %, or
//! the state turns non-finite, or a solver fails: a growing mode, not a
//! transient. A run is *unbounded* when any cell leaves the initial range
//! by more than 1e-3 of that range. The Taylor–Green vortex at large CFL
//! shows a one-off kinetic-energy rise in its first steps (the lagged
//! pressure and convecting flux of the first large step) that then stays
//! constant or decays; its size is written to the CSV (and at CFL 10,
//! the largest the guard accepts, recorded), and it is not counted as an
//! instability because it does not grow.
//!
//! **Diffusion.** The species diffusion is implicit (matrix). The
//! momentum's `eps mu grad u` part is implicit, the transposed and
//! dilatational parts explicit; for a Fourier mode the explicit part
//! (`mu/3 grad div u` for uniform voidage) has an eigenvalue at most a third
//! of the implicit Laplacian's, so `|G| = |1 - r/3 s| / (1 + r s) <= 1` for
//! every diffusion number `r`: no explicit limit. The check runs both at a
//! diffusion number `nu dt / h^2 = 1000` (the momentum one on a frozen
//! non-uniform voidage so that `div u != 0` and the explicit parts act).
//!
//! **Guard.** No instability is found up to the largest CFL tried (200 for
//! the species, 100 for the momentum), so the case guard `gas.cfl_max <= 10`
//! refuses nothing that is unstable and stays as it is; `guard_margin` is
//! the largest stable CFL tried over 10. The boundedness limits are below
//! 10 but above the default `cfl_max = 1`: `bounded_margin_default` records
//! the smallest over the default.
//!
//! ## Scheme and grid (`wp_gas_scheme`)
//! The manufactured solutions of [`crate::verify::gas`]: the steady 3D
//! species MMS (mean absolute error of `w`) and the VANS MMS (rms face
//! velocity error at `t = 0.1`, `dt = 5e-4`), per scheme on 3-4 grids,
//! against the median wall time of the run. Observed orders between the two
//! finest grids; the cheapest point within a stated error (species: L1
//! error 1e-2; VANS: rms 2e-3) is named.
//!
//! ## Pressure tolerance (`wp_pressure_tol`)
//! A reacting column (the gas budget scene of `verification/gas/budgets`,
//! run for 150 steps of 5e-4 s, 0.75 residence times): 8 x 3 x 40 cells, inflow at the bottom with
//! reactant 0.01, outlet on the top quarter of one side, a travelling
//! voidage wave, drag, a first-order sink. Per pressure relative tolerance
//! (1e-2 .. 1e-10): the continuity error (the gas budget's relative global
//! residual, and the local one, `max |div(eps u) + d eps/dt| dt / eps` over
//! cells and steps) and the downstream species error (the time-mean
//! flux-weighted outlet reactant over the last third, relative to the
//! tightest tolerance), against the median wall time.

use crate::gas::convection::k_sup;
use crate::gas::{Gas, GasParams, Scheme};
use crate::grid::{Boundaries, Grid, Patch, PatchKind, Side, SideBc, Wall};
use crate::linsolve::SolverParams;
use crate::verify::gas::tight;
use crate::verify::registry::CheckFn;
use crate::verify::work_precision::{timed, Study};
use crate::verify::{e2s, CheckContext, CheckOutput, Measured};
use std::f64::consts::PI;
use std::fmt::Write;

pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("stability_gas_cfl", cfl as CheckFn),
        ("wp_gas_scheme", wp_scheme as CheckFn),
        ("wp_pressure_tol", wp_pressure as CheckFn),
    ]
}

const SCHEMES: [(Scheme, &str); 3] = [
    (Scheme::Upwind, "upwind"),
    (Scheme::Barton, "barton"),
    (Scheme::VanLeer, "van_leer"),
];

/// The largest upper CFL tried for the species (momentum: [`TG_CFL_MAX`]).
const SPECIES_CFL_MAX: f64 = 200.0;
const TG_CFL_MAX: f64 = 100.0;
/// The case guard's largest accepted `gas.cfl_max` (src/case/gas.rs).
const CASE_CFL_MAX: f64 = 10.0;

// --- theory -----------------------------------------------------------------

/// `max_theta |G(theta)|` of backward Euler, implicit upwind and the
/// explicit correction `L(theta)` at CFL `c`.
fn amplification(c: f64, l: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 1..=720 {
        let th = PI * i as f64 / 720.0;
        // z = 1 - e^{-i th}
        let z = (1.0 - th.cos(), th.sin());
        let lv = l(th);
        let lz = (lv.0 * z.0 - lv.1 * z.1, lv.0 * z.1 + lv.1 * z.0);
        let num = (1.0 - c * lz.0, -c * lz.1);
        let den = (1.0 + c * z.0, c * z.1);
        let g = (num.0.hypot(num.1)) / den.0.hypot(den.1);
        worst = worst.max(g);
    }
    worst
}

/// The linear regimes: (name, `L(theta)` as (re, im)).
#[allow(clippy::type_complexity)]
fn linear_regimes() -> Vec<(&'static str, Box<dyn Fn(f64) -> (f64, f64)>)> {
    vec![
        ("upwind", Box::new(|_| (0.0, 0.0))),
        ("lud", Box::new(|th: f64| (0.5 * (1.0 - th.cos()), 0.5 * th.sin()))),
        ("central", Box::new(|th: f64| (0.5 * (th.cos() - 1.0), 0.5 * th.sin()))),
        ("fromm", Box::new(|th: f64| (0.0, 0.5 * th.sin()))),
    ]
}

// --- runs -------------------------------------------------------------------

#[derive(Clone, Copy, Debug)]
enum Profile {
    Smooth,
    Sharp,
}

/// What an advection run did.
#[derive(Debug, Clone, Copy)]
struct Run {
    /// Energy: max over the last half over max over the first quarter.
    sustained: f64,
    /// Energy: max over the run over the initial value.
    transient: f64,
    /// Largest excursion beyond the initial range, over the range.
    overshoot: f64,
}

impl Run {
    fn unstable(&self) -> bool {
        self.sustained.is_nan() || self.sustained > 1.01
    }
    fn unbounded(&self) -> bool {
        self.overshoot.is_nan() || self.overshoot > 1e-3
    }
    const FAILED: Run = Run {
        sustained: f64::INFINITY,
        transient: f64::INFINITY,
        overshoot: f64::INFINITY,
    };
}

/// Energy history -> (sustained, transient).
fn growth(hist: &[f64]) -> (f64, f64) {
    let n = hist.len();
    let e0 = hist[0];
    let first = hist[..=n / 4].iter().fold(0.0f64, |a, &b| a.max(b));
    let last = hist[n / 2..].iter().fold(0.0f64, |a, &b| a.max(b));
    let all = hist.iter().fold(0.0f64, |a, &b| a.max(b));
    (last / first, all / e0)
}

/// Periodic 1D advection of a species at CFL `c` (and diffusion number
/// `fo = D dt / h^2`), `n` cells, `steps` steps.
fn species_run(scheme: Scheme, p: Profile, c: f64, fo: f64, n: usize, steps: usize) -> Result<Run, String> {
    let h = 1.0 / n as f64;
    let g = Grid::new([n, 1, 1], [1.0, h, h], [0.0; 3]);
    let mut sides = [SideBc::Wall(Wall::FreeSlip); 6];
    sides[0] = SideBc::Periodic;
    sides[1] = SideBc::Periodic;
    let bc = Boundaries::new(&g, sides, vec![]).map_err(|e| e.message)?;
    let u = if c > 0.0 { 1.0 } else { 0.0 };
    let dt = if c > 0.0 { c * h } else { 1e-3 };
    let params = GasParams {
        rho: 1.0,
        dt,
        scheme,
        species: tight(1e-13),
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![("a".into(), fo * h * h / dt, 0.0)]);
    // Past the case guard on purpose: the limit itself is sought.
    gas.params.cfl_max = f64::INFINITY;
    let mut rng = crate::rng::Rng::new(3);
    g.for_each_cell(|i, j, k, cc| {
        let x = g.cell_centre(i, j, k)[0];
        gas.species[0].w[cc] = match p {
            Profile::Smooth => 0.5 + 0.25 * (2.0 * PI * x).sin(),
            Profile::Sharp => {
                if (0.25..0.75).contains(&x) {
                    0.75
                } else {
                    0.25
                }
            }
        } + rng.range(-1e-6, 1e-6);
    });
    for f in 0..=n as isize {
        gas.u[0][g.idx(f, 0, 0)] = u;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    g.for_each_cell(|_, _, _, cc| {
        lo = lo.min(gas.species[0].w[cc]);
        hi = hi.max(gas.species[0].w[cc]);
    });
    let energy = |gas: &Gas| {
        let (mut s, mut m) = (0.0, 0.0);
        g.for_each_cell(|_, _, _, cc| m += gas.species[0].w[cc]);
        m /= n as f64;
        g.for_each_cell(|_, _, _, cc| s += (gas.species[0].w[cc] - m).powi(2));
        s
    };
    let mut hist = vec![energy(&gas)];
    let mut over: f64 = 0.0;
    for _ in 0..steps {
        if let Err(e) = gas.step_species() {
            eprintln!("species run {scheme:?} c = {c}: {e}");
            return Ok(Run::FAILED);
        }
        let e = energy(&gas);
        if !e.is_finite() {
            return Ok(Run::FAILED);
        }
        hist.push(e);
        g.for_each_cell(|_, _, _, cc| {
            let w = gas.species[0].w[cc];
            over = over.max((w - hi) / (hi - lo)).max((lo - w) / (hi - lo));
        });
    }
    let (sustained, transient) = growth(&hist);
    Ok(Run {
        sustained,
        transient,
        overshoot: over,
    })
}

/// The inviscid (or viscous: `fo = nu dt / h^2`) 2D Taylor–Green vortex on
/// `n^2` cells at CFL `c` (`c = 0`: `dt` from `fo` alone), `steps` steps; a
/// frozen non-uniform voidage when `fo > 0`.
fn tg_run(scheme: Scheme, c: f64, fo: f64, n: usize, steps: usize) -> Result<Run, String> {
    let l = 2.0 * PI;
    let h = l / n as f64;
    let g = Grid::new([n, n, 1], [l, l, h], [0.0; 3]);
    let mut sides = [SideBc::Periodic; 6];
    sides[4] = SideBc::Wall(Wall::FreeSlip);
    sides[5] = SideBc::Wall(Wall::FreeSlip);
    let bc = Boundaries::new(&g, sides, vec![]).map_err(|e| e.message)?;
    let params = GasParams {
        rho: 1.0,
        mu: 0.0,
        dt: 1.0,
        scheme,
        pressure: tight(1e-12),
        momentum: tight(1e-12),
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![]);
    if fo > 0.0 {
        g.for_each_cell(|i, j, _, cc| {
            let x = g.cell_centre(i, j, 0);
            gas.eps[cc] = 0.7 + 0.2 * x[0].sin() * (2.0 * x[1]).sin();
        });
        gas.eps_next.copy_from_slice(&gas.eps);
    }
    let mut rng = crate::rng::Rng::new(4);
    for d in 0..2 {
        for j in 0..n as isize {
            for i in 0..n as isize {
                let x = g.face_centre(d, i, j, 0);
                let v = if d == 0 {
                    x[0].sin() * x[1].cos()
                } else {
                    -x[0].cos() * x[1].sin()
                };
                gas.u[d][g.idx(i, j, 0)] = v + rng.range(-1e-6, 1e-6);
            }
        }
    }
    g.for_each_cell(|i, j, _, cc| {
        let x = g.cell_centre(i, j, 0);
        gas.p[cc] = 0.25 * ((2.0 * x[0]).cos() + (2.0 * x[1]).cos());
    });
    gas.apply_velocity_bc();
    let c1 = gas.cfl().0; // the CFL at dt = 1 s
    gas.params.dt = if c > 0.0 { c / c1 } else { 1.0 };
    if fo > 0.0 {
        gas.params.mu = fo * h * h / gas.params.dt;
    }
    // Past the case guard on purpose.
    gas.params.cfl_max = f64::INFINITY;
    let ke = |gas: &Gas| {
        let mut s = 0.0;
        g.for_each_cell(|_, _, _, cc| s += gas.u[0][cc].powi(2) + gas.u[1][cc].powi(2));
        s
    };
    let mut hist = vec![ke(&gas)];
    for _ in 0..steps {
        if gas.step().is_err() {
            return Ok(Run::FAILED);
        }
        let k = ke(&gas);
        if !k.is_finite() {
            return Ok(Run::FAILED);
        }
        hist.push(k);
    }
    let (sustained, transient) = growth(&hist);
    Ok(Run {
        sustained,
        transient,
        overshoot: 0.0,
    })
}

/// Geometric bisection of the CFL in `[lo, hi]` where `fails` starts
/// (`lo` passes, `hi` fails) to a ratio `1 + rel`.
fn bisect(mut lo: f64, mut hi: f64, rel: f64, mut fails: impl FnMut(f64) -> Result<bool, String>) -> Result<f64, String> {
    if fails(lo)? {
        return Err(format!("CFL {lo} already fails"));
    }
    if !fails(hi)? {
        return Err(format!("CFL {hi} still passes"));
    }
    while hi / lo > 1.0 + rel {
        let mid = (lo * hi).sqrt();
        if fails(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo * hi).sqrt())
}

fn cfl(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let (n_sp, steps_sp) = if ctx.full { (128, 1000) } else { (64, 200) };
    let (n_tg, steps_tg) = if ctx.full { (32, 200) } else { (16, 60) };
    let tg_cfls: &[f64] = if ctx.full {
        &[1.0, 2.0, 5.0, 10.0, 30.0, TG_CFL_MAX]
    } else {
        &[2.0, 10.0, TG_CFL_MAX]
    };
    // Linear theory.
    let mut csv = String::from(
        "# von Neumann: max over theta of |G|, backward Euler + implicit upwind + explicit correction\nregime,cfl,max_amplification\n",
    );
    let mut amp_max: f64 = 0.0;
    for (name, l) in linear_regimes() {
        for i in -8..=12 {
            let c = 10f64.powf(i as f64 / 4.0);
            let a = amplification(c, &l);
            amp_max = amp_max.max(a);
            let _ = writeln!(csv, "{name},{c:.4e},{a:.12}");
        }
    }
    out.measured.push(Measured::against(
        "linear_max_amplification",
        amp_max,
        1.0,
        "von Neumann: |G| <= 1 for every CFL in 0.01..1000 (no linear limit)",
    ));
    // Boundedness: theory 2 / K, runs bisected.
    csv += "\n# boundedness: square wave, first CFL with an overshoot above 1e-3 of the range\nscheme,k_sup,theory_cfl,found_cfl\n";
    let mut bounded_min = f64::INFINITY;
    for (scheme, name) in &SCHEMES[1..] {
        let k = k_sup(*scheme);
        let theory = 2.0 / k;
        let found = bisect(0.5, 4.0, 0.02, |c| {
            let r = species_run(*scheme, Profile::Sharp, c, 0.0, n_sp, steps_sp)?;
            Ok(r.unbounded())
        })?;
        let _ = writeln!(csv, "{name},{k:.6},{theory:.4},{found:.4}");
        out.measured.push(Measured::against(
            format!("bounded_limit_{name}"),
            found,
            theory,
            "sufficient bound c <= 2/K, K = sup psi(r)/r of the scheme's face value",
        ));
        bounded_min = bounded_min.min(found);
    }
    // Upwind stays bounded, and every scheme stable, up to a large CFL.
    csv += "\n# species advection: energy growth and overshoot\nscheme,profile,cfl,sustained_growth,transient_growth,overshoot\n";
    let sp_cfls: &[f64] = &[0.5, 2.0, 10.0, SPECIES_CFL_MAX];
    let mut upwind_over: f64 = 0.0;
    for (scheme, name) in SCHEMES {
        let mut worst: f64 = 0.0;
        for p in [Profile::Smooth, Profile::Sharp] {
            for &c in sp_cfls {
                let r = species_run(scheme, p, c, 0.0, n_sp, steps_sp)?;
                let _ = writeln!(csv, "{name},{p:?},{c},{:.6},{:.6},{:.3e}", r.sustained, r.transient, r.overshoot);
                worst = worst.max(r.sustained);
                if scheme == Scheme::Upwind {
                    upwind_over = upwind_over.max(r.overshoot);
                }
            }
        }
        out.measured
            .push(Measured::value(format!("species_sustained_growth_{name}"), worst));
    }
    out.measured.push(Measured::value("upwind_overshoot_max", upwind_over));
    // Momentum: Taylor-Green vortex.
    csv += "\n# momentum: inviscid Taylor-Green vortex, kinetic energy\nscheme,cfl,sustained_growth,transient_growth\n";
    let mut transient10: f64 = 0.0;
    for (scheme, name) in SCHEMES {
        let mut worst: f64 = 0.0;
        for &c in tg_cfls {
            let r = tg_run(scheme, c, 0.0, n_tg, steps_tg)?;
            let _ = writeln!(csv, "{name},{c},{:.6},{:.6}", r.sustained, r.transient);
            if c == CASE_CFL_MAX {
                transient10 = transient10.max(r.transient);
            }
            worst = if r.unstable() { f64::INFINITY } else { worst.max(r.sustained) };
        }
        out.measured
            .push(Measured::value(format!("momentum_sustained_growth_{name}"), worst));
    }
    out.measured.push(Measured::value("momentum_transient_growth_cfl10", transient10));
    // Diffusion at a diffusion number of 1000 (no convection).
    let fo = 1000.0;
    let rs = species_run(Scheme::Barton, Profile::Sharp, 0.0, fo, n_sp, 50)?;
    let rm = tg_run(Scheme::Barton, 0.0, fo, n_tg, 50)?;
    let _ = writeln!(
        csv,
        "\n# diffusion number {fo}: species (sustained, transient, overshoot) {:.6} {:.6} {:.3e}; momentum on non-uniform voidage {:.6} {:.6}",
        rs.sustained, rs.transient, rs.overshoot, rm.sustained, rm.transient
    );
    out.measured.push(Measured::value("diffusion_species_energy_growth", rs.transient));
    out.measured.push(Measured::value("diffusion_species_overshoot", rs.overshoot));
    out.measured.push(Measured::value("diffusion_momentum_energy_growth", rm.transient));
    // Guard margins.
    out.measured
        .push(Measured::value("guard_margin", TG_CFL_MAX.min(SPECIES_CFL_MAX) / CASE_CFL_MAX));
    out.measured.push(Measured::value("bounded_margin_default", bounded_min / 1.0));
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    let path = ctx.out.join("gas_cfl_limits.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(e2s)?;
    eprint!("{csv}");
    out.artifacts.push(path);
    Ok(out)
}

// --- work–precision: scheme and grid ------------------------------------------

/// Observed order between the last two points of a line of grids `ns`.
fn order_of(errs: &[f64], ns: &[usize]) -> f64 {
    let m = errs.len();
    (errs[m - 2] / errs[m - 1]).ln() / (ns[m - 1] as f64 / ns[m - 2] as f64).ln()
}

fn wp_scheme(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let repeats = if ctx.full { 3 } else { 1 };
    let sp_grids: &[usize] = if ctx.full { &[8, 16, 24, 32] } else { &[8, 12, 16] };
    let vm_grids: &[usize] = if ctx.full { &[8, 16, 32] } else { &[8, 16] };
    let (sp_target, vm_target) = (1e-2, 2e-3);
    let mut sp = Study::new(
        "Species MMS (3D, steady): L1 error of w against wall time",
        "mean absolute error of w",
    );
    let mut vm = Study::new(
        "VANS MMS (2D, t = 0.1, dt = 5e-4): rms velocity error against wall time",
        "rms face-velocity error [m/s]",
    );
    for (scheme, name) in SCHEMES {
        let mut errs = Vec::new();
        for &n in sp_grids {
            let (e, t) = timed(repeats, || crate::verify::gas::species_mms_error(n, scheme))?;
            sp.push(name, format!("{n}^3"), t, e);
            errs.push(e);
        }
        out.measured
            .push(Measured::value(format!("species_order_{name}"), order_of(&errs, sp_grids)));
        let mut errs = Vec::new();
        for &n in vm_grids {
            let (e, t) = timed(repeats, || {
                let (_, e) = crate::verify::gas::vans_run(n, 5e-4, 0.1, scheme)?;
                Ok((e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt())
            })?;
            vm.push(name, format!("{n}^2"), t, e);
            errs.push(e);
        }
        out.measured
            .push(Measured::value(format!("vans_order_{name}"), order_of(&errs, vm_grids)));
    }
    let mut note = String::new();
    for (tag, study, target) in [("species", &sp, sp_target), ("vans", &vm, vm_target)] {
        match study.cheapest_within(0.0, 0.0, target) {
            Some((m, p)) => {
                let _ = writeln!(
                    note,
                    "{tag}: cheapest within {target:e}: {m} {} ({:.3e} s, error {:.3e})",
                    p.setting, p.cost_s, p.error
                );
                out.measured.push(Measured::value(
                    format!("{tag}_cheapest_is_limited"),
                    if m == "upwind" { 0.0 } else { 1.0 },
                ));
                // The cheapest adequate upwind point, if any, over the cheapest overall.
                let up = study.lines.iter().find(|l| l.method == "upwind").and_then(|l| {
                    l.points
                        .iter()
                        .filter(|q| q.error <= target)
                        .map(|q| q.cost_s)
                        .min_by(f64::total_cmp)
                });
                let _ = writeln!(
                    note,
                    "{tag}: cheapest adequate upwind: {}",
                    up.map_or("none on these grids".to_string(), |c| format!("{c:.3e} s ({:.1}x)", c / p.cost_s))
                );
            }
            None => return Err(format!("{tag}: no setting reaches {target:e}")),
        }
    }
    eprint!("{note}");
    let mut a = sp.write(ctx.out, "wp_gas_scheme_species")?;
    a.extend(vm.write(ctx.out, "wp_gas_scheme_vans")?);
    let np = ctx.out.join("wp_gas_scheme_cheapest.txt");
    crate::output::write_atomic(&np, note.as_bytes()).map_err(e2s)?;
    a.push(np);
    out.artifacts = a;
    Ok(out)
}

// --- work–precision: pressure tolerance ---------------------------------------

/// The reacting column; returns (global budget residual max, local
/// continuity residual max, time-mean outlet reactant, pressure CG
/// iterations of the run).
fn column_run(ptol: f64) -> Result<(f64, f64, f64, usize), String> {
    let n = [8, 3, 40];
    let ext = [0.02, 0.0075, 0.1];
    let g = Grid::new(n, ext, [0.0; 3]);
    let patches = vec![
        Patch {
            name: "inlet".into(),
            side: Side::ZLo,
            lo: [0.0, 0.0],
            hi: [ext[0], ext[1]],
            kind: PatchKind::Inflow {
                velocity: 1.0,
                species: vec![0.01],
                superficial: false,
            },
        },
        Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, 0.75 * ext[2]],
            hi: [ext[1], ext[2]],
            kind: PatchKind::Outflow { pressure: 0.0 },
        },
    ];
    let bc = Boundaries::new(&g, [SideBc::Wall(Wall::FreeSlip); 6], patches).map_err(|e| e.message)?;
    let dt = 5e-4;
    let params = GasParams {
        dt,
        gravity: [0.0, 0.0, -9.81],
        budgets: true,
        pressure: SolverParams {
            rel_tol: ptol,
            abs_tol: 1e-300,
            max_iter: 2000,
        },
        species: tight(1e-13),
        momentum: tight(1e-12),
        cfl_max: 2.0,
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![("reactant".into(), 2e-5, 0.0)]);
    let field = |x: [f64; 3], t: f64| 0.7 + 0.15 * (60.0 * x[2] - 30.0 * t).sin() * (150.0 * x[0]).cos();
    g.for_each_cell(|i, j, k, c| {
        gas.eps[c] = field(g.cell_centre(i, j, k), 0.0);
        gas.species[0].sink_coef[c] = 10.0;
        gas.drag_coef[2][c] = 1e3;
        gas.force[2][c] = 1e3 * 0.1;
    });
    let steps = 150;
    let (mut gmax, mut lmax, mut wsum, mut wn): (f64, f64, f64, usize) = (0.0, 0.0, 0.0, 0);
    let mut iters = 0;
    let per = gas.bc.periodic;
    for s in 0..steps {
        let t1 = (s + 1) as f64 * dt;
        let mut eo = gas.eps.clone();
        g.fill_ghosts_mirror(&mut eo, per);
        g.for_each_cell(|i, j, k, c| gas.eps_next[c] = field(g.cell_centre(i, j, k), t1));
        let info = gas.step().map_err(e2s)?;
        iters += info.pressure.iterations;
        gmax = gmax.max(info.budget.ok_or("no budget")?.relative);
        // Local continuity residual with the new voidage (ghosts mirrored by the step).
        let en = &gas.eps;
        let u = &gas.u;
        g.for_each_cell(|_, _, _, c| {
            let mut div = 0.0;
            for (d, ud) in u.iter().enumerate() {
                let sd = g.stride(d);
                let ef = |f: usize| 0.5 * (en[f - sd] + en[f]);
                div += (ef(c + sd) * ud[c + sd] - ef(c) * ud[c]) / g.h[d];
            }
            lmax = lmax.max(((div + (en[c] - eo[c]) / dt) * dt / en[c]).abs());
        });
        if 3 * s >= 2 * steps {
            wsum += gas.outflow().1[0];
            wn += 1;
        }
    }
    Ok((gmax, lmax, wsum / wn as f64, iters))
}

fn wp_pressure(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let repeats = if ctx.full { 3 } else { 1 };
    let tols: &[f64] = if ctx.full {
        &[1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10]
    } else {
        &[1e-2, 1e-4, 1e-6, 1e-10]
    };
    let mut runs = Vec::new();
    for &tol in tols {
        let (r, t) = timed(repeats, || column_run(tol))?;
        runs.push((tol, r, t));
    }
    let w_ref = runs.last().ok_or("no runs")?.1 .2;
    let mut sp = Study::new(
        "Pressure tolerance: outlet reactant error against wall time",
        "relative outlet reactant difference to tol 1e-10",
    );
    let mut co = Study::new(
        "Pressure tolerance: continuity error against wall time",
        "max local continuity residual |div(eps u) + d eps/dt| dt / eps",
    );
    for &(tol, (gmax, lmax, w, it), t) in &runs {
        let err = (w - w_ref).abs() / w_ref;
        let label = format!("{tol:.0e}");
        let p = sp.push("pcg + multigrid", label.clone(), t, err);
        p.extra.push(("outlet_w".into(), w));
        p.extra.push(("budget_rel_residual".into(), gmax));
        p.extra.push(("local_continuity".into(), lmax));
        p.extra.push(("pressure_iterations".into(), it as f64));
        co.push("local residual", label.clone(), t, lmax);
        co.push("global budget residual", label, t, gmax);
    }
    // The cheapest tolerance (median wall time) whose species error is
    // within 1 % of the tightest, and the loosest such tolerance (the same
    // when the cost falls with the tolerance; by wall time the choice
    // among tolerances of nearly equal cost is noise, so the recorded
    // quantity is the loosest adequate one, with its pressure iterations).
    let (m, p) = sp.cheapest_within(0.0, 0.0, 0.01).ok_or("no tolerance within 1 %")?;
    let loosest = runs
        .iter()
        .find(|r| (r.1 .2 - w_ref).abs() / w_ref <= 0.01)
        .ok_or("no tolerance within 1 %")?;
    let tightest = runs.last().unwrap();
    let note = format!(
        "cheapest (median wall time) within 1 % outlet reactant of tol 1e-10: {m} tol {} ({:.3e} s, error {:.3e}); \
         loosest within 1 %: tol {:.0e} ({:.3e} s, {} pressure iterations); tightest {:.3e} s, {} iterations\n",
        p.setting, p.cost_s, p.error, loosest.0, loosest.2, loosest.1 .3, tightest.2, tightest.1 .3
    );
    eprint!("{note}");
    // Continuity residual against tolerance: least-squares slope in log-log
    // over the tolerances down to 1e-6 (below that round-off takes over).
    let pts: Vec<(f64, f64)> = runs.iter().filter(|r| r.0 >= 1e-6).map(|r| (r.0.log10(), r.1 .1.log10())).collect();
    let nx = pts.len() as f64;
    let (sx, sy) = (pts.iter().map(|p| p.0).sum::<f64>(), pts.iter().map(|p| p.1).sum::<f64>());
    let sxx = pts.iter().map(|p| p.0 * p.0).sum::<f64>();
    let sxy = pts.iter().map(|p| p.0 * p.1).sum::<f64>();
    let slope = (nx * sxy - sx * sy) / (nx * sxx - sx * sx);
    let first = &runs[0];
    out.measured.push(Measured::value("loosest_adequate_log10_tol", loosest.0.log10()));
    out.measured.push(Measured::value(
        "iterations_ratio_loosest_adequate",
        loosest.1 .3 as f64 / tightest.1 .3 as f64,
    ));
    out.measured
        .push(Measured::value("species_rel_error_loosest", (first.1 .2 - w_ref).abs() / w_ref));
    out.measured.push(Measured::value("continuity_slope", slope));
    out.measured
        .push(Measured::value("continuity_local_tightest", runs.last().unwrap().1 .1));
    out.measured
        .push(Measured::value("continuity_budget_tightest", runs.last().unwrap().1 .0));
    out.measured.push(Measured::value("outlet_reactant_tightest", w_ref));
    let mut a = sp.write(ctx.out, "wp_pressure_tol_species")?;
    a.extend(co.write(ctx.out, "wp_pressure_tol_continuity")?);
    let np = ctx.out.join("wp_pressure_tol_cheapest.txt");
    crate::output::write_atomic(&np, note.as_bytes()).map_err(e2s)?;
    a.push(np);
    out.artifacts = a;
    Ok(out)
}
