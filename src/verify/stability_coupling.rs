//! Stability limits of the coupling (issue 7): the explicit particle-side
//! drag at high beta, and the kernel width below which the voidage spikes.
//!
//! ## Drag (`stability_drag`)
//! A uniform bed of 990 particles of 100 um (2500 kg/m^3, solids fraction
//! 0.30, random non-overlapping positions) in air, in a periodic box of
//! 4 x 4 x 4 cells of 3 d, gravity off (the stability of the drag does not
//! depend on what the mean slip balances). The particles start with a common
//! velocity `V0 = 1 um/s` along x plus random fluctuations of up to `V0`
//! per component; the gas is at rest. `Re_p < 1e-5`, so `K_p` does not
//! depend on the slip, and the particles never touch. The gas step is `f tau` with `tau = min_p m_p / K_p`
//! of the initial state, 8 DEM sub-steps (explicit) or a DEM step of `tau / 4`
//! (semi-implicit),
//! soft contacts with `t_c = 3 tau` (the DEM step at most `t_c / 6`).
//!
//! Theory (module docs of [`crate::coupling`]): with the gas implicit and the
//! particle explicit, a uniform slip evolves as `w' = w (1 - x)/(1 + b)`,
//! `x = K_p dt/m_p`, `b = beta dt/(eps rho) = x phi rho_p/(eps rho)` (here
//! `b / x` = 893: the collective mode is stable for any `x`), while the
//! patterns of particle velocities that put little momentum on the gas
//! (990 particles against 192 unknowns) evolve nearly as `1 - x`: the exact
//! linear theory with the coupling's weights is `drag_modes`, with
//! velocity Verlet's half-kick lag on top (in `drag`). Run criterion: unstable when the largest
//! particle velocity fluctuation (about the particles' mean) after 60 gas
//! steps exceeds its initial value, or the run stops (non-finite state,
//! runaway overlap). Stable runs end near the mixture's cell-scale velocity
//! differences, 0.04 of the initial fluctuation. Bisection of `f`
//! in [1, 4] to 1 % (0.25 % in the full tier).
//!
//! The semi-implicit particle drag is run at 10 and 100 `tau`, 10 gas steps
//! each, with the same criterion. Its
//! momentum exchange over the first gas step is measured against the exact
//! relaxation of each particle towards the gas velocity it was given,
//! `m_p (1 - e^{-x_p}) (u_p - v_p)` over the gas's `K_p dt (u_p - v_p)`:
//! the gas and the particles then exchange different amounts in a
//! transient, `(1 - e^{-x})/x` of the gas's (0.79 at x = 0.5, 0.10 at
//! x = 10), where the explicit drag is conservative to round-off.
//!
//! ## Kernel width (`stability_kernel_width`)
//! Definition: the voidage *spikes* when the mapped voidage of a cell
//! changes with a particle's position faster than the particle's own volume
//! fraction in that cell can: a sphere crossing a face changes it at most at
//! its largest cross-section over its volume, `3/(2 d)` per metre, times
//! `V_p / V_cell`. The kernel's cell weight changes at
//! `max |delta(x) - delta(x - h)|` (1D), times the weights across (`<= 1`,
//! one for a particle centred in its cell when `2 a <= h`), i.e. `15/(16 a)`
//! for a kernel narrower than the cell: spikes for `a < (15/24) d`
//! ([`crate::coupling::kernel::MIN_HALF_WIDTH_DIAMETERS`]), for any cell size
//! `h >= 1.25 d`; for smaller cells the limit is lower (computed from the
//! kernel, [`crate::coupling::kernel::max_weight_slope`]).
//! Runs: one 1 mm particle moving along x at 5 cm/s through a periodic row of
//! cells (centred in y and z of its cell), in still air, crossing one face in
//! 200 gas steps of `d/50` each; the largest `|eps^{n+1} - eps^n| / |x^{n+1} - x^n|`
//! over cells and steps, over `(V_p/V_cell) 3/(2 d)`, is the spike ratio;
//! the half-width where it reaches 1 is bisected (to 0.5 %, 0.1 % full) for
//! cells of 4 d and of 1 d.
//!
//! Guard (a choice): the case validation refuses `kernel_half_width` below
//! 15/24 with an error naming the field, the width and the limit. It is a
//! fixed number of diameters, not a function of the grid, because the limit
//! does not depend on the cell size for `h >= 1.25 d` (every sensible
//! CFD-DEM grid); for smaller cells the guard is conservative (the full tier
//! measures by how much). The centroid method spikes by construction and
//! stays available (it is chosen by name).

use crate::case::Case;
use crate::closures::contact::Vec3;
use crate::coupling::kernel::{max_cell_weight, max_weight_slope, Method, MIN_HALF_WIDTH_DIAMETERS};
use crate::simulation::Simulation;
use crate::verify::registry::CheckFn;
use crate::verify::{e2s, particle_list, CheckContext, CheckOutput, Measured};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("stability_drag", drag as CheckFn),
        ("stability_kernel_width", kernel_width as CheckFn),
    ]
}

/// Air, SI.
const MU: f64 = 1.8e-5;
const RHO: f64 = 1.2;
const RHO_P: f64 = 2500.0;

/// The bed's particle diameter, m, and mean velocity, m/s.
const D_BED: f64 = 100e-6;
const V0: f64 = 1e-6;
const CELLS: usize = 4;
const PHI: f64 = 0.30;

/// Positions and velocities of the bed (deterministic).
fn bed_particles() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let l = CELLS as f64 * 3.0 * D_BED;
    let n = (PHI * l * l * l / (PI / 6.0 * D_BED.powi(3))).round() as usize;
    let mut rng = crate::rng::Rng::new(23);
    // Random sequential addition, 2 % clearance between spheres.
    let xs = super::random_spheres(&mut rng, n, D_BED, l, 1.02 * D_BED, 2_000_000);
    let mut vs: Vec<[f64; 3]> = (0..xs.len()).map(|_| [0; 3].map(|_| rng.range(-V0, V0))).collect();
    // Fluctuations of zero mean, then the common velocity along x.
    for k in 0..3 {
        let mean = vs.iter().map(|v| v[k]).sum::<f64>() / vs.len() as f64;
        for v in vs.iter_mut() {
            v[k] -= mean;
        }
    }
    for v in vs.iter_mut() {
        v[0] += V0;
    }
    (xs, vs)
}

/// The bed with gas step `dt_gas` and `sub_steps`, contact time `t_c` (s).
fn bed(dt_gas: f64, sub_steps: usize, t_c: f64, implicit: bool) -> Result<Simulation, String> {
    let (xs, vs) = bed_particles();
    let l = CELLS as f64 * 3.0 * D_BED;
    let dt = dt_gas / sub_steps as f64;
    let m = RHO_P * PI * D_BED.powi(3) / 6.0;
    let e: f64 = 0.9;
    let k_n = 0.5 * m * (PI * PI + e.ln().powi(2)) / (t_c * t_c);
    let mode = if implicit { "semi_implicit" } else { "explicit" };
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, 0.0]\nmax_overlap = 0.5\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n:e}, e_n = {e}, e_t = 0.9, mu = 0.0 }}\n{}\
         [gas]\ncells = [{CELLS}, {CELLS}, {CELLS}]\nextent = [{l:e}, {l:e}, {l:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\n\
         gravity = [0.0, 0.0, 0.0]\npressure_tolerance = 1e-12\nwalls = {{ default = \"periodic\" }}\n\
         [coupling]\nsub_steps = {sub_steps}\nkernel_half_width = 1.5\nbudgets = true\nparticle_drag = \"{mode}\"\n",
        particle_list(&xs, Some(&vs), D_BED, false),
    );
    let case = Case::from_toml(&text, Path::new(".")).map_err(e2s)?;
    let mut sim = Simulation::new(case).map_err(e2s)?;
    // Past the explicit drag's guard on purpose: the limit itself is sought.
    sim.coupling.as_mut().ok_or("the bed is coupled")?.response_guard = false;
    Ok(sim)
}

/// The bed's initial state as the explicit drag sees it.
struct BedTheory {
    /// The shortest drag response time `m_p / K_p`, s.
    tau: f64,
    /// The mean `K_p / m_p`, 1/s.
    mean_rate: f64,
    particles: usize,
    /// The largest eigenvalue of `X (I - P)` over `K_p dt / m_p` of the
    /// fastest particle (see [`drag_modes`]), per velocity component.
    lambda: [f64; 3],
}

/// The linear theory of the bed with the coupling's own weights. With the
/// gas implicit and its inertia neglected against the drag
/// (`eps rho / dt` over `beta`: 1/(940 x) here), a gas velocity unknown takes
/// the drag-weighted mean of the particle velocities on it,
/// `u_f = sum_p K_p W_pf v_p / sum_p K_p W_pf`, and a gas step maps the
/// particle velocities by `v' = v - X (I - P) v`, `X = diag(K_p dt/m_p)`,
/// `(P v)_p = sum_f W_pf u_f`. `I - P` is self-adjoint and positive
/// semi-definite in the `K`-weighted product (`P` is a contraction there,
/// the weights of a particle summing to one), so the eigenvalues of
/// `X (I - P)` are real, in `[0, max x_p]`, and the step is stable while the
/// largest is below 2: `dt < 2 tau / lambda` with `lambda` the largest
/// eigenvalue for `tau = min m_p/K_p` (power iteration, 400 sweeps).
fn drag_modes() -> Result<BedTheory, String> {
    let mut sim = bed(1e-3, 10, 1e-3, false)?;
    let (c, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_ref().unwrap());
    c.map(gas, dem).map_err(e2s)?;
    let p = &dem.particles;
    let n = p.len();
    let rates: Vec<f64> = (0..n).map(|i| c.k_drag[i] * p.inv_mass[i]).collect();
    let max = rates.iter().cloned().fold(0.0, f64::max);
    let mean = rates.iter().sum::<f64>() / n as f64;
    let g = &gas.grid;
    let mut lambda = [0.0; 3];
    for (d, lam) in lambda.iter_mut().enumerate() {
        let nf = gas.drag_coef[d].len();
        let mut den = vec![0.0; nf];
        for i in 0..n {
            crate::coupling::kernel::for_each_weight(c.weights.row(i).axes(Some(d)), |a, b, cc, wt| {
                den[g.idx(a, b, cc)] += c.k_drag[i] * wt
            });
        }
        let mut rng = crate::rng::Rng::new(5 + d as u64);
        let mut v: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut est = 0.0;
        for _ in 0..400 {
            let mut num = vec![0.0; nf];
            for (i, vi) in v.iter().enumerate() {
                crate::coupling::kernel::for_each_weight(c.weights.row(i).axes(Some(d)), |a, b, cc, wt| {
                    num[g.idx(a, b, cc)] += c.k_drag[i] * wt * vi
                });
            }
            let mut y = vec![0.0; n];
            for (i, yi) in y.iter_mut().enumerate() {
                let mut pv = 0.0;
                crate::coupling::kernel::for_each_weight(c.weights.row(i).axes(Some(d)), |a, b, cc, wt| {
                    let f = g.idx(a, b, cc);
                    pv += wt * num[f] / den[f];
                });
                *yi = rates[i] / max * (v[i] - pv);
            }
            let norm = y.iter().map(|a| a * a).sum::<f64>().sqrt();
            let prev = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            est = norm / prev;
            v = y.iter().map(|a| a / norm).collect();
        }
        *lam = est;
    }
    Ok(BedTheory {
        tau: 1.0 / max,
        mean_rate: mean,
        particles: n,
        lambda,
    })
}

/// The largest particle velocity fluctuation about the particles' mean, m/s.
fn max_fluctuation(sim: &Simulation) -> f64 {
    let p = &sim.dem.as_ref().unwrap().particles;
    let n = p.len() as f64;
    let mean = p.v.iter().fold(Vec3::zeros(), |a, v| a + v) / n;
    p.v.iter().map(|v| (v - mean).norm()).fold(0.0, f64::max)
}

/// What one bed run gives.
struct BedRun {
    /// Largest fluctuation at the end over at the start (infinite: stopped).
    growth: f64,
    /// First gas step: the net x drag impulse of the particles over the gas's
    /// ([`crate::coupling::ExchangeReport`]).
    net_ratio: f64,
    /// First gas step: sum over particles of the drag impulse received over
    /// that of the gas's side, `|K_p dt (u_p - v_p^n)|`.
    exchange_ratio: f64,
    /// The same ratio from each particle's exact relaxation.
    exchange_theory: f64,
}

/// DEM sub-steps per gas step of the explicit runs (the DEM step at most
/// `tau / 2`, `t_c / 5`; the particles never touch at these speeds).
const EXPLICIT_SUB_STEPS: usize = 8;

/// The bed at gas step `f tau` for `steps` gas steps.
fn bed_run(f: f64, tau: f64, implicit: bool, steps: usize) -> Result<BedRun, String> {
    let dt_gas = f * tau;
    let sub = if implicit {
        ((dt_gas / (0.25 * tau)).ceil() as usize).max(8)
    } else {
        EXPLICIT_SUB_STEPS
    };
    let mut sim = bed(dt_gas, sub, 3.0 * tau, implicit)?;
    let start = max_fluctuation(&sim);
    let mut out = BedRun {
        growth: f64::INFINITY,
        net_ratio: f64::NAN,
        exchange_ratio: f64::NAN,
        exchange_theory: f64::NAN,
    };
    for s in 0..steps {
        if sim.step().is_err() {
            return Ok(out);
        }
        if s == 0 {
            let c = sim.coupling.as_ref().unwrap();
            let p = &sim.dem.as_ref().unwrap().particles;
            out.net_ratio = c.last.drag_particles[0] / c.last.drag_gas[0];
            // Per particle, in the mapping's order (`slots`: the DEM may have
            // re-sorted since): the impulse received, the gas's side
            // `K_p dt (u_p - v_p^n)`, and the exact relaxation under the drag
            // and the held pressure force `F`:
            // `m (1 - e^{-x}) (u_p - v_p^n) + F tau_p (1 - e^{-x} - x)`.
            let slots = c.diag.slots(&p.id);
            let (mut got, mut gas_side, mut exact) = (0.0, 0.0, 0.0);
            for (i, s) in slots.iter().enumerate() {
                let Some(k) = *s else { continue };
                let slip = c.u_p[k] - c.v_dep[k];
                let x = c.k_drag[k] * p.inv_mass[i] * dt_gas;
                let tau_p = 1.0 / (c.k_drag[k] * p.inv_mass[i]);
                let e1 = -(-x).exp_m1();
                got += (dt_gas * c.f_drag[k]).norm();
                gas_side += (c.k_drag[k] * dt_gas * slip).norm();
                exact += (p.mass[i] * e1 * slip + (tau_p * (e1 - x)) * c.f_pressure[k]).norm();
            }
            out.exchange_ratio = got / gas_side;
            out.exchange_theory = exact / gas_side;
        }
        let m = max_fluctuation(&sim);
        if !m.is_finite() || m > 1e3 * start {
            return Ok(out);
        }
    }
    out.growth = max_fluctuation(&sim) / start;
    Ok(out)
}

/// Bisection of the explicit drag's stable `f = dt / tau` in `[lo, hi]`.
fn drag_limit(tau: f64, mut lo: f64, mut hi: f64, rel: f64, csv: &mut String) -> Result<f64, String> {
    let probe = |f: f64, csv: &mut String| -> Result<bool, String> {
        let r = bed_run(f, tau, false, 60)?;
        let _ = writeln!(csv, "explicit,{f:.5},60,{:.4e}", r.growth);
        Ok(r.growth <= 1.0)
    };
    if !probe(lo, csv)? {
        return Err(format!("dt = {lo} tau is already unstable"));
    }
    if probe(hi, csv)? {
        return Err(format!("dt = {hi} tau is still stable"));
    }
    while hi - lo > rel * lo {
        let mid = 0.5 * (lo + hi);
        if probe(mid, csv)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

fn drag(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let th = drag_modes()?;
    let (tau, mean_rate, n) = (th.tau, th.mean_rate, th.particles);
    let lambda = th.lambda.iter().cloned().fold(0.0, f64::max);
    // The first half kick of a gas step still uses the previous step's
    // force (velocity Verlet: the force of the end of the last DEM step), a
    // fraction `s = 1/(2 sub_steps)` of the step: `e' = e - (1 - s) mu e - s mu e_old`
    // for a mode of drag number `mu`, whose root -1 is at `mu = 2/(1 - 2 s)`.
    let s_lag = 0.5 / EXPLICIT_SUB_STEPS as f64;
    let theory = 2.0 / ((1.0 - 2.0 * s_lag) * lambda);
    let l = CELLS as f64 * 3.0 * D_BED;
    let phi = n as f64 * PI / 6.0 * D_BED.powi(3) / (l * l * l);
    let loading = phi * RHO_P / ((1.0 - phi) * RHO);
    let mut csv = format!(
        "# tau = min m_p/K_p = {tau:.5e} s, mean K_p/m_p = {mean_rate:.5e} 1/s, {n} particles, solids fraction {phi:.4}, \
         b/x = phi rho_p/(eps rho) = {loading:.1}: uniform-slip limit x < 2 + b (none here); \
         largest eigenvalue of X(I-P) over max x per component {:.5} {:.5} {:.5}: limit 2/((1 - 2 s) lambda) = {theory:.5} tau \
         with the half-kick lag s = {s_lag} (2/lambda = {:.5} tau without it)\n\
         particle_drag,dt_over_tau,gas_steps,fluctuation_growth\n",
        th.lambda[0],
        th.lambda[1],
        th.lambda[2],
        2.0 / lambda
    );
    let rel = if ctx.full { 0.0025 } else { 0.01 };
    let found = drag_limit(tau, 1.0, 4.0, rel, &mut csv)?;
    out.measured.push(Measured::against(
        "drag_limit_explicit",
        found,
        theory,
        "forward Euler on the bed's particle velocity modes, |1 - lambda_max(X (I - P))| < 1, in units of min m_p/K_p",
    ));
    // The guard refuses dt > m_p/K_p (x > 1).
    out.measured.push(Measured::value("guard_margin", found / 1.0));
    for f in [10.0, 100.0] {
        let r = bed_run(f, tau, true, 10)?;
        let _ = writeln!(csv, "semi_implicit,{f:.5},10,{:.4e}", r.growth);
        out.measured.push(Measured::value(format!("semi_implicit_growth_{f:.0}"), r.growth));
    }
    // The momentum exchanged over the first gas step, particles over gas.
    let mut ex = String::from("particle_drag,dt_over_tau,net_x_ratio,per_particle_ratio,theory\n");
    for (tag, f, implicit) in [
        ("explicit", 0.5, false),
        ("semi_implicit", 0.5, true),
        ("semi_implicit", 10.0, true),
    ] {
        let r = bed_run(f, tau, implicit, 1)?;
        let _ = writeln!(ex, "{tag},{f},{:.6},{:.6},{:.6}", r.net_ratio, r.exchange_ratio, r.exchange_theory);
        let f_tag = if f < 1.0 { "0p5".to_string() } else { format!("{f:.0}") };
        if implicit {
            out.measured.push(Measured::against(
                format!("exchange_ratio_{tag}_{f_tag}"),
                r.exchange_ratio,
                r.exchange_theory,
                "each particle's exact relaxation towards its gas velocity under the held pressure force, over K_p dt (u_p - v_p^n)",
            ));
        } else {
            out.measured.push(Measured::against(
                format!("exchange_net_{tag}_{f_tag}"),
                r.net_ratio,
                1.0,
                "the explicit exchange is conservative by construction",
            ));
        }
    }
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    for (name, text) in [("drag_limits.csv", &csv), ("drag_exchange.csv", &ex)] {
        let path = ctx.out.join(name);
        crate::output::write_atomic(&path, text.as_bytes()).map_err(e2s)?;
        out.artifacts.push(path);
    }
    Ok(out)
}

/// The particle diameter of the kernel-width runs, m, and its speed, m/s.
const D_K: f64 = 1e-3;
const V_K: f64 = 0.05;

/// Spike ratio of one run: a particle crossing one face of cells of
/// `h_over_d` diameters with a kernel of `c` diameters (see the module docs).
fn spike_ratio(c: f64, h_over_d: f64) -> Result<f64, String> {
    let h = h_over_d * D_K;
    let step = D_K / 50.0;
    let dt_gas = step / V_K;
    // A row of cells along x, wide enough for the kernel across.
    let ny = ((2.0 * c * D_K / h).ceil() as usize + 1).max(3) | 1;
    let nx = ny.max(6);
    let (lx, ly) = (nx as f64 * h, ny as f64 * h);
    let yc = (ny / 2) as f64 * h + 0.5 * h;
    let x0 = (nx / 2) as f64 * h - 0.5 * h;
    let m = RHO_P * PI * D_K.powi(3) / 6.0;
    let dt = dt_gas / 10.0;
    let tc = 20.0 * dt;
    let k_n = 0.5 * m * (PI * PI + 0.81f64.ln().powi(2)) / (tc * tc);
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, 0.0]\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n:e}, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
         [gas]\ncells = [{nx}, {ny}, {ny}]\nextent = [{lx:e}, {ly:e}, {ly:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\n\
         gravity = [0.0, 0.0, 0.0]\nwalls = {{ default = \"periodic\" }}\n\
         [coupling]\nsub_steps = 10\nkernel_half_width = 1.5\n",
        particle_list(&[[x0, yc, yc]], Some(&[[V_K, 0.0, 0.0]]), D_K, false),
    );
    let case = Case::from_toml(&text, Path::new(".")).map_err(e2s)?;
    let mut sim = Simulation::new(case).map_err(e2s)?;
    // Past the case guard on purpose: the coupling maps with `c` from now on.
    sim.coupling.as_mut().unwrap().params.method = Method::Kernel { half_width_diameters: c };
    let steps = (h / step).round() as usize;
    let vol = h * h * h;
    let scale = (PI / 6.0 * D_K.powi(3) / vol) * 1.5 / D_K;
    let mut prev: Option<(f64, Vec<f64>)> = None;
    let mut worst: f64 = 0.0;
    for _ in 0..=steps {
        let x = sim.dem.as_ref().unwrap().particles.x[0][0];
        sim.step().map_err(e2s)?;
        // eps now holds the voidage mapped from `x` (the start of the step).
        let eps = sim.gas.as_ref().unwrap().eps.clone();
        if let Some((xp, ep)) = &prev {
            let dx = (x - xp).abs();
            let de = eps.iter().zip(ep).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            worst = worst.max(de / dx);
        }
        prev = Some((x, eps));
    }
    Ok(worst / scale)
}

/// The spike ratio of the kernel's formula (particle centred across).
fn spike_theory(c: f64, h_over_d: f64) -> f64 {
    let (a, h) = (c * D_K, h_over_d * D_K);
    max_weight_slope(a, h) * max_cell_weight(a, h).powi(2) / (1.5 / D_K)
}

/// Bisection of `g(c) = 1` for a decreasing `g` in `[lo, hi]`.
fn bisect(mut g: impl FnMut(f64) -> Result<f64, String>, mut lo: f64, mut hi: f64, rel: f64) -> Result<f64, String> {
    if g(lo)? <= 1.0 || g(hi)? > 1.0 {
        return Err(format!("no crossing of 1 in [{lo}, {hi}]"));
    }
    while hi - lo > rel * lo {
        let mid = 0.5 * (lo + hi);
        if g(mid)? > 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

fn kernel_width(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let rel = if ctx.full { 0.001 } else { 0.005 };
    let mut csv = String::from("h_over_d,half_width_diameters,spike_ratio,theory\n");
    for (h_over_d, tag) in [(4.0, "h4d"), (1.0, "h1d")] {
        let found = bisect(
            |c| {
                let r = spike_ratio(c, h_over_d)?;
                let _ = writeln!(csv, "{h_over_d},{c:.5},{r:.5},{:.5}", spike_theory(c, h_over_d));
                Ok(r)
            },
            0.2,
            1.5,
            rel,
        )?;
        let theory = bisect(|c| Ok(spike_theory(c, h_over_d)), 0.2, 1.5, 1e-9)?;
        out.measured.push(Measured::against(
            format!("kernel_width_limit_{tag}"),
            found,
            theory,
            "the kernel's largest cell-weight slope max|delta(x) - delta(x - h)| times the weights across equals a sphere's 3/(2 d)",
        ));
        if h_over_d >= 1.25 {
            out.measured.push(Measured::value("guard_margin", MIN_HALF_WIDTH_DIAMETERS / found));
        } else {
            out.measured.push(Measured::value(
                format!("guard_conservatism_{tag}"),
                MIN_HALF_WIDTH_DIAMETERS / found,
            ));
        }
    }
    let path = ctx.out.join("kernel_width_limits.csv");
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(e2s)?;
    out.artifacts.push(path);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One mobile 50 um particle in still air (tau = m/K of about 17 ms at
    /// eps = 1) with a gas step of `dt_gas`.
    fn one_small_particle(dt_gas: f64, mode: &str) -> Result<Simulation, String> {
        let d: f64 = 50e-6;
        let dt = dt_gas / 100.0;
        let m = RHO_P * PI * d.powi(3) / 6.0;
        let tc = 10.0 * dt;
        let k_n = 0.5 * m * (PI * PI + 0.81f64.ln().powi(2)) / (tc * tc);
        let text = format!(
            "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, 0.0]\n\
             contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n:e}, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
             [gas]\ncells = [3, 3, 3]\nextent = [6e-4, 6e-4, 6e-4]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\n\
             gravity = [0.0, 0.0, 0.0]\nwalls = {{ default = \"periodic\" }}\n\
             [coupling]\nsub_steps = 100\nparticle_drag = \"{mode}\"\n",
            particle_list(&[[3e-4, 3e-4, 3e-4]], Some(&[[1e-3, 0.0, 0.0]]), d, false),
        );
        Simulation::new(Case::from_toml(&text, Path::new(".")).map_err(e2s)?).map_err(e2s)
    }

    /// The explicit drag's guard names the particle, its response time and
    /// the gas step; the semi-implicit drag takes the same step, and its
    /// particle ends at the gas velocity (x = 3: e^-3 of the slip is left).
    #[test]
    fn explicit_drag_guard_and_semi_implicit_past_it() {
        let mut sim = one_small_particle(0.05, "explicit").unwrap();
        let e = sim.step().expect_err("refused").to_string();
        assert!(
            e.contains("drag response time m_p/K_p") && e.contains("shorter than the gas step 5e-2 s") && e.contains("reduce gas.dt"),
            "{e}"
        );
        let mut sim = one_small_particle(0.05, "semi_implicit").unwrap();
        for _ in 0..4 {
            sim.step().unwrap();
        }
        let v = sim.dem.as_ref().unwrap().particles.v[0][0];
        let u_mean = sim.coupling.as_ref().unwrap().u_p[0][0];
        assert!((v - u_mean).abs() < 1e-3 * 1e-3, "v {v} against the gas {u_mean}");
        // Below the response time the explicit drag runs.
        let mut sim = one_small_particle(0.005, "explicit").unwrap();
        sim.step().unwrap();
    }

    /// The implicit kick relaxes a particle exactly: with a constant force
    /// `F` and gas velocity `u`, `v(t) = v_inf + (v0 - v_inf) exp(-t K/m)`,
    /// `v_inf = u + F/K`, for any `dt K/m` (here 0.05 and 5 per DEM step), and
    /// the impulse it reports is `m (v - v0) - F t`.
    #[test]
    fn implicit_drag_kick_is_the_exact_relaxation() {
        for rate_dt in [0.05, 5.0] {
            let mut sim = one_small_particle(0.005, "explicit").unwrap();
            let dem = sim.dem.as_mut().unwrap();
            let dt = dem.dt;
            let rate = rate_dt / dt;
            let m = dem.particles.mass[0];
            let u = Vec3::new(2e-3, -1e-3, 0.5e-3);
            let f = Vec3::new(0.0, 0.0, -m * 9.81);
            dem.external_force = vec![f];
            dem.implicit_drag = vec![crate::dem::ImplicitDrag {
                rate,
                u,
                impulse: Vec3::zeros(),
            }];
            dem.prime();
            let v0 = dem.particles.v[0];
            let n = 40;
            for _ in 0..n {
                dem.step().unwrap();
            }
            let t = n as f64 * dt;
            let v_inf = u + f / (m * rate);
            let want = v_inf + (v0 - v_inf) * (-rate * t).exp();
            let got = dem.particles.v[0];
            assert!((got - want).norm() < 1e-12 * want.norm(), "{rate_dt}: {got:?} vs {want:?}");
            let imp = m * (got - v0) - f * t;
            assert!((dem.implicit_drag[0].impulse - imp).norm() < 1e-9 * imp.norm(), "{rate_dt}");
        }
    }

    /// The kernel guard refuses half-widths below 15/24 diameters, naming
    /// the field, the width and the limit, and accepts the limit itself.
    #[test]
    fn narrow_kernels_are_refused() {
        let case = |c: f64| {
            format!(
                "[simulation]\nduration = 0.01\n[particles]\ndt = 5e-6\n\
                 contact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n\
                 [[particles.init]]\nkind = \"list\"\nparticles = [{{ x = [0.005, 0.005, 0.005], d = 0.8e-3 }}]\n\
                 [gas]\ncells = [4, 4, 4]\nextent = [0.01, 0.01, 0.01]\nrho = 1.2\nmu = 2e-5\ndt = 5e-5\n\
                 [coupling]\nsub_steps = 10\nkernel_half_width = {c}\n"
            )
        };
        let Err(e) = Case::from_toml(&case(0.6), Path::new(".")) else {
            panic!("a kernel of 0.6 diameters was accepted")
        };
        assert_eq!(e.key, "coupling.kernel_half_width");
        assert!(e.message.contains("0.6 diameters is below the limit 0.625"), "{e}");
        assert!(Case::from_toml(&case(MIN_HALF_WIDTH_DIAMETERS), Path::new(".")).is_ok());
        // The centroid method is chosen by name and is not refused.
        let centroid = case(0.3).replace("kernel_half_width", "method = \"centroid\"\nkernel_half_width");
        assert!(Case::from_toml(&centroid, Path::new(".")).is_ok());
    }
}
