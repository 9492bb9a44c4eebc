//! Coupling verification checks (cases in `verification/coupling/`).
//!
//! Every scene is an ordinary coupled case (particles, gas, `[coupling]`),
//! written as TOML text here so that parameter sweeps stay in one place, and
//! run through [`Simulation`] exactly as `cfddem run` would.

use super::registry::CheckFn;
use super::{e2s, particle_list, CheckContext, CheckOutput, Measured};
use crate::case::Case;
use crate::closures::contact::Vec3;
use crate::closures::drag::{DragInput, DragModel};
use crate::coupling::Coupling;
use crate::output::plot::{Plot, Series, Style};
use crate::simulation::Simulation;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The coupling checks, by name.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("coupling_settling", settling as CheckFn),
        ("coupling_kernel_conservation", kernel_conservation as CheckFn),
        ("coupling_packed_bed_beetstra2007", |c| packed_bed(c, DragModel::Beetstra2007)),
        ("coupling_packed_bed_wen_yu1966", |c| packed_bed(c, DragModel::WenYu1966)),
        ("coupling_packed_bed_gidaspow1994", |c| packed_bed(c, DragModel::Gidaspow1994)),
        ("coupling_packed_bed_di_felice1994", |c| packed_bed(c, DragModel::DiFelice1994)),
        ("coupling_packed_bed_koch_hill2001", |c| packed_bed(c, DragModel::KochHill2001)),
        ("coupling_reactor", reactor as CheckFn),
        ("coupling_dilution", dilution as CheckFn),
        ("coupling_momentum_budget", momentum_budget as CheckFn),
        ("coupling_coarse_kernel", coarse_kernel as CheckFn),
        ("coupling_min_fluidisation", min_fluidisation as CheckFn),
    ]
}

/// Air and glass of the riser (SCENES.md), SI.
const MU: f64 = 2e-5;
const RHO: f64 = 1.2;
const RHO_P: f64 = 2500.0;
const D_AB: f64 = 1.6e-5;

fn build(text: &str) -> Result<Simulation, String> {
    let case = Case::from_toml(text, Path::new(".")).map_err(e2s)?;
    Simulation::new(case).map_err(e2s)
}

/// A soft linear contact whose contact time is `10 dt` for mass `m` (kg):
/// the scenes below have no contacts, the law only satisfies the DEM step guard.
fn soft_contact(m: f64, dt: f64) -> String {
    let e: f64 = 0.9;
    let tc = 10.0 * dt;
    let k_n = 0.5 * m * (PI * PI + e.ln().powi(2)) / (tc * tc);
    format!("contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n:e}, e_n = {e}, e_t = 0.9, mu = 0.0 }}\n")
}

// ---------------------------------------------------------------------------
// 1. Single-particle settling.

/// Terminal velocity of a sphere in still air from the force balance
/// `3 pi mu d eps F v = V_p (rho_p - rho) g`, with the law at `eps = 1`
/// (bisection to 1e-13 relative).
fn terminal_velocity(model: DragModel, d: f64) -> f64 {
    let vp = PI * d * d * d / 6.0;
    let weight = vp * (RHO_P - RHO) * 9.81;
    let (mut lo, mut hi) = (1e-12, 200.0);
    for _ in 0..200 {
        let v = 0.5 * (lo + hi);
        let f = model.f(DragInput {
            eps: 1.0,
            re: RHO * v * d / MU,
        });
        if 3.0 * PI * MU * d * f * v > weight {
            hi = v;
        } else {
            lo = v;
        }
    }
    0.5 * (lo + hi)
}

struct Settle {
    v_final: f64,
    slip_final: f64,
    /// (time, velocity) samples, s and m/s (downward positive).
    history: Vec<(f64, f64)>,
    eps_p: f64,
}

/// One particle of diameter `d` released from rest at the top of a closed
/// 1 x 1 x n column (free-slip sides, outflow on top) of cells 60 d wide.
fn settle(model: DragModel, d: f64, v_t: f64, dt_gas: f64, t_end: f64) -> Result<Settle, String> {
    let h = 60.0 * d;
    let fall = 1.2 * v_t * t_end + 4.0 * h;
    let nz = ((fall / h).ceil() as usize).max(8);
    let lz = nz as f64 * h;
    let dt = dt_gas / 10.0;
    let m = RHO_P * PI * d.powi(3) / 6.0;
    let text = format!(
        "[simulation]\nduration = {t_end:e}\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, -9.81]\n{}materials = [{{ name = \"glass\", density = {RHO_P} }}]\n{}\
         [gas]\ncells = [1, 1, {nz}]\nextent = [{h:e}, {h:e}, {lz:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\ngravity = [0.0, 0.0, -9.81]\n\
         walls = {{ default = \"free_slip\" }}\npressure_tolerance = 1e-12\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"top\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{h:e}, {h:e}]\npressure = 0.0\n\
         [coupling]\ndrag = {{ model = \"{}\" }}\nsub_steps = 10\nkernel_half_width = 1.5\n",
        soft_contact(m, dt),
        particle_list(&[[0.5 * h, 0.5 * h, lz - 2.0 * h]], None, d, false),
        model.name()
    );
    let mut sim = build(&text)?;
    let n = (t_end / dt_gas).round() as usize;
    let mut history = Vec::with_capacity(n + 1);
    history.push((0.0, 0.0));
    for s in 1..=n {
        sim.step().map_err(e2s)?;
        let v = -sim.dem.as_ref().unwrap().particles.v[0][2];
        history.push((s as f64 * dt_gas, v));
    }
    let c = sim.coupling.as_ref().unwrap();
    let dem = sim.dem.as_ref().unwrap();
    let v = dem.particles.v[0];
    // Slip from the drag force: F_d = K_p (u - v).
    let slip = c.f_drag[0].norm() / c.k_drag[0];
    let _ = v;
    Ok(Settle {
        v_final: history.last().unwrap().1,
        slip_final: slip,
        history,
        eps_p: c.diag.eps[0],
    })
}

fn settling(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let mut csv = String::from("case,d_m,re_t,v_t_force_balance,v_code,slip_code,eps_p\n");
    // Schiller–Naumann single sphere over Re_t = 0.1 .. 1000 (diameters for
    // glass in air, from the same force balance).
    let (mut code_pts, mut exact_pts) = (Vec::new(), Vec::new());
    for (label, d) in [
        ("re0p1", 2.933e-5),
        ("re1", 6.554e-5),
        ("re10", 1.618e-4),
        ("re100", 4.811e-4),
        ("re1000", 1.649e-3),
    ] {
        let model = DragModel::SchillerNaumann1935;
        let v_t = terminal_velocity(model, d);
        let tau = RHO_P * d * d / (18.0 * MU);
        // Within 1e-3 of terminal after 7 v_t/g (Stokes: e^-7; faster at high Re).
        let t_end = 7.0 * v_t / 9.81;
        // A fiftieth of the drag response time, and at most half a cell of travel.
        let dt_gas = (tau / 200.0).min(0.5 * 60.0 * d / v_t);
        let s = settle(model, d, v_t, dt_gas, t_end)?;
        let re_t = RHO * v_t * d / MU;
        let _ = writeln!(
            csv,
            "{label},{d:e},{re_t:.4},{v_t:.6e},{:.6e},{:.6e},{:.8}",
            s.v_final, s.slip_final, s.eps_p
        );
        code_pts.push((re_t, s.v_final));
        exact_pts.push((re_t, v_t));
        out.measured.push(Measured::against(
            format!("v_terminal_{label}"),
            s.v_final,
            v_t,
            format!("force balance with Schiller-Naumann, Re_t = {re_t:.3}"),
        ));
        out.measured.push(Measured::against(
            format!("slip_terminal_{label}"),
            s.slip_final,
            v_t,
            "force balance with Schiller-Naumann",
        ));
    }
    // The glass bead with Beetstra (MODEL.md: 4.868 m/s).
    {
        let d = 0.85e-3;
        let model = DragModel::Beetstra2007;
        let v_t = terminal_velocity(model, d);
        let s = settle(model, d, v_t, 0.5 * 60.0 * d / v_t, 7.0 * v_t / 9.81)?;
        let _ = writeln!(
            csv,
            "beetstra_glass,{d:e},{:.4},{v_t:.6e},{:.6e},{:.6e},{:.8}",
            RHO * v_t * d / MU,
            s.v_final,
            s.slip_final,
            s.eps_p
        );
        out.measured.push(Measured::value("v_terminal_glass_beetstra", s.v_final));
        out.measured.push(Measured::against(
            "slip_terminal_glass_beetstra",
            s.slip_final,
            v_t,
            "force balance with Beetstra F(phi -> 0)",
        ));
        out.measured.push(Measured::value("force_balance_glass_beetstra", v_t));
    }
    let plot = Plot::new(
        "Single sphere settling in air (glass, Schiller-Naumann)",
        "terminal Reynolds number Re_t [-]",
        "terminal velocity [m/s]",
    )
    .log_log()
    .with(Series::new("cfddem (coupled run)", code_pts, Style::Markers))
    .with(Series::new("force balance", exact_pts, Style::Dashed));
    let svg = ctx.out.join("settling_velocity.svg");
    plot.write(&svg).map_err(e2s)?;
    out.artifacts.push(svg);
    // Early-time relaxation at Re_t = 0.01: v(t) = v_t (1 - exp(-t/tau_t)),
    // tau_t = m / (3 pi mu d F_t) with F_t the law at the terminal state.
    {
        let d = 1.351e-5;
        let model = DragModel::SchillerNaumann1935;
        let v_t = terminal_velocity(model, d);
        let m = RHO_P * PI * d.powi(3) / 6.0;
        let f_t = model.f(DragInput {
            eps: 1.0,
            re: RHO * v_t * d / MU,
        });
        let tau_t = m / (3.0 * PI * MU * d * f_t);
        let dt_gas = tau_t / 400.0;
        let s = settle(model, d, v_t, dt_gas, 2.0 * tau_t)?;
        let mut worst: f64 = 0.0;
        let mut at_tau = f64::NAN;
        for &(t, v) in &s.history {
            if t <= 0.0 {
                continue;
            }
            let exact = v_t * (1.0 - (-t / tau_t).exp());
            if t <= 2.0 * tau_t {
                worst = worst.max((v - exact).abs() / v_t);
            }
            if (t - tau_t).abs() < 0.5 * dt_gas {
                at_tau = v / exact;
            }
        }
        out.measured.push(Measured::against(
            "relaxation_ratio_at_tau_re0p01",
            at_tau,
            1.0,
            "v(tau)/[v_t (1 - 1/e)]",
        ));
        out.measured.push(Measured::value("relaxation_max_error_re0p01", worst));
    }
    let path = ctx.out.join("settling.csv");
    std::fs::write(&path, csv).map_err(e2s)?;
    out.artifacts.push(path);
    Ok(out)
}

// ---------------------------------------------------------------------------
// 2. Kernel conservation next to walls and in the outlet region.

fn kernel_conservation(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let d = 0.85e-3;
    // A riser-like box: 8 x 5 x 12 cells of 2.5 x 1.2 x 2.5 mm, outlet on the
    // top of x_lo, particles at walls, in corners and across the outlet.
    let (lx, ly, lz) = (0.02, 0.006, 0.03);
    let mut rng = crate::rng::Rng::new(7);
    let r = 0.5 * d;
    let mut xs = Vec::new();
    let mut vs = Vec::new();
    let spots = [
        [r, r, r],
        [lx - r, ly - r, lz - r],
        [r, 0.5 * ly, lz - r],
        [r, r, 0.8 * lz],
        [0.5 * lx, r, 0.5 * lz],
        [lx - r, 0.5 * ly, r],
        [0.3 * lx, ly - r, 0.2 * lz],
    ];
    for s in spots {
        xs.push(s);
    }
    for _ in 0..40 {
        xs.push([rng.range(r, lx - r), rng.range(r, ly - r), rng.range(r, lz - r)]);
    }
    // Drop overlapping ones (keep the first).
    let mut keep: Vec<[f64; 3]> = Vec::new();
    for x in xs {
        if keep
            .iter()
            .all(|y| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>() > (1.01 * d).powi(2))
        {
            keep.push(x);
        }
    }
    for _ in &keep {
        vs.push([rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 3.0)]);
    }
    let dt = 5e-6;
    let m = RHO_P * PI * d.powi(3) / 6.0;
    let scene = |method: &str| {
        format!(
            "[simulation]\nduration = 1e-4\n[particles]\ndt = {dt:e}\n{}{}\
             [gas]\ncells = [8, 5, 12]\nextent = [{lx}, {ly}, {lz}]\nrho = {RHO}\nmu = {MU}\ndt = 5e-5\nwalls = {{ default = \"no_slip\" }}\n\
             [[gas.species]]\nname = \"reactant\"\nd_ab = {D_AB}\ninitial = 1.0\n\
             [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{lx}, {ly}]\nvelocity = 2.0\nspecies = {{ reactant = 1.0 }}\n\
             [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"x_lo\"\nlo = [0.0, {}]\nhi = [{ly}, {lz}]\npressure = 0.0\n\
             [coupling]\nsub_steps = 10\nmethod = \"{method}\"\nkernel_half_width = 1.5\n[[coupling.reactions]]\nspecies = \"reactant\"\nk_r = 100.0\n",
            soft_contact(m, dt),
            particle_list(&keep, Some(&vs), d, false),
            0.7 * lz
        )
    };
    for method in ["kernel", "centroid"] {
        let mut sim = build(&scene(method))?;
        let (gas, dem, c) = (sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap(), sim.coupling.as_mut().unwrap());
        // A non-uniform gas velocity, so that the interpolation is tested too.
        let g = gas.grid.clone();
        for comp in 0..3 {
            let u = &mut gas.u[comp];
            for (i, v) in u.iter_mut().enumerate() {
                let [a, b, k] = g.ijk(i);
                *v = 1.0 + 0.3 * a as f64 - 0.2 * b as f64 + 0.05 * (k * k) as f64 + comp as f64;
            }
        }
        c.map(gas, dem).map_err(e2s)?;
        let vol = g.cell_volume();
        let p = dem.particles.clone();
        // Volume.
        let vp: f64 = c.last.particle_volume;
        let vol_err = (c.last.deposited_volume - vp).abs() / vp;
        // Momentum coefficients and the transpose property of interpolation.
        let mut err_k: f64 = 0.0;
        let mut err_kv: f64 = 0.0;
        let mut err_interp: f64 = 0.0;
        for comp in 0..3 {
            let bx = crate::gas::unknown_box(&g, gas.bc.periodic, comp);
            let (mut sk, mut skv, mut sku) = (0.0, 0.0, 0.0);
            g.for_each_in(&bx, |_, _, _, f| {
                sk += vol * gas.drag_coef[comp][f];
                skv += vol * gas.force[comp][f];
                sku += vol * gas.drag_coef[comp][f] * gas.u[comp][f];
            });
            let pk: f64 = c.k_drag.iter().sum();
            let pkv: f64 = (0..p.len()).map(|i| c.k_drag[i] * p.v[i][comp]).sum();
            err_k = err_k.max((sk - pk).abs() / pk);
            err_kv = err_kv.max((skv - pkv).abs() / (0..p.len()).map(|i| (c.k_drag[i] * p.v[i][comp]).abs()).sum::<f64>());
            // Drag with u from the same weights (the forces stage), against the faces.
            c.forces(gas, dem);
            let _ = &p;
            let pku: f64 = (0..p.len())
                .map(|i| c.f_drag[i][comp] + c.k_drag[i] * dem.particles.v[i][comp])
                .sum();
            err_interp = err_interp.max((sku - pku).abs() / sku.abs());
        }
        // Species sink coefficient.
        let mut ss = 0.0;
        let sink = &gas.species[0].sink_coef;
        g.for_each_cell(|_, _, _, cc| ss += vol * sink[cc]);
        let alpha: f64 = {
            let p = &dem.particles;
            (0..p.len())
                .map(|i| {
                    let dd = 2.0 * p.radius[i];
                    let kmt = c.diag.k_mt[0][i];
                    let k_eff = 100.0 * kmt / (6.0 / dd * kmt + 100.0);
                    RHO * PI * dd * dd * k_eff
                })
                .sum()
        };
        let err_s = (ss - alpha).abs() / alpha;
        out.measured.push(Measured::value(format!("{method}_volume_rel_error"), vol_err));
        out.measured.push(Measured::value(format!("{method}_drag_coef_rel_error"), err_k));
        out.measured.push(Measured::value(format!("{method}_drag_force_rel_error"), err_kv));
        out.measured
            .push(Measured::value(format!("{method}_interpolation_transpose_rel_error"), err_interp));
        out.measured
            .push(Measured::value(format!("{method}_species_sink_rel_error"), err_s));
    }
    // d(eps)/dt of a particle moving at constant velocity, against the
    // analytic rate -(V_p/V_c) v . grad W (the kernel's derivative).
    {
        let mut sim = build(&scene("kernel"))?;
        let (gas, dem, c) = (sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap(), sim.coupling.as_mut().unwrap());
        let g = gas.grid.clone();
        let n = dem.particles.len();
        let i0 = 4; // the particle at the y_lo wall
        let x0 = dem.particles.x[i0];
        let v = Vec3::new(0.3, 0.1, 2.0);
        let h = 1e-6; // s
        let mut at = |t: f64| -> Vec<f64> {
            for i in 0..n {
                if i != i0 {
                    dem.particles.x[i] = Vec3::new(-1.0, -1.0, -1.0);
                }
            }
            dem.particles.x[i0] = x0 + t * v;
            c.map(gas, dem).unwrap();
            gas.eps_next.clone()
        };
        let (a, b) = (at(-0.5 * h), at(0.5 * h));
        // Analytic rate at t = 0 from the 1D kernels.
        let axes: [crate::coupling::kernel::Axis; 3] = std::array::from_fn(|dd| crate::coupling::kernel::Axis {
            x0: g.origin[dd],
            h: g.h[dd],
            n: g.n[dd],
            periodic: false,
        });
        let rk = 1.5 * 2.0 * dem.particles.radius[i0];
        let vp = 4.0 / 3.0 * PI * dem.particles.radius[i0].powi(3);
        let w1 = |dd: usize, i: isize, x: f64| -> f64 {
            let ax = &axes[dd];
            let lo = ax.x0 + i as f64 * ax.h;
            let hi = lo + ax.h;
            let int = |l: f64, u: f64| crate::coupling::kernel::p_int((u - x) / rk) - crate::coupling::kernel::p_int((l - x) / rk);
            let x1 = ax.x0 + ax.length();
            int(lo, hi) + int(2.0 * ax.x0 - hi, 2.0 * ax.x0 - lo) + int(2.0 * x1 - hi, 2.0 * x1 - lo)
        };
        let dw1 = |dd: usize, i: isize, x: f64| -> f64 {
            // d/dx_p of the 1D weight: -(delta(hi - x) - delta(lo - x)) with images.
            let ax = &axes[dd];
            let lo = ax.x0 + i as f64 * ax.h;
            let hi = lo + ax.h;
            let x1 = ax.x0 + ax.length();
            let dl = |b: f64| crate::coupling::kernel::delta(b - x, rk);
            -(dl(hi) - dl(lo)) - (dl(2.0 * ax.x0 - lo) - dl(2.0 * ax.x0 - hi)) - (dl(2.0 * x1 - lo) - dl(2.0 * x1 - hi))
        };
        let xp = [x0[0], x0[1], x0[2]];
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        g.for_each_cell(|i, j, k, cc| {
            let ii = [i, j, k];
            let wv: [f64; 3] = std::array::from_fn(|dd| w1(dd, ii[dd], xp[dd]));
            let dv: [f64; 3] = std::array::from_fn(|dd| dw1(dd, ii[dd], xp[dd]));
            let dwdt = v[0] * dv[0] * wv[1] * wv[2] + v[1] * wv[0] * dv[1] * wv[2] + v[2] * wv[0] * wv[1] * dv[2];
            let exact = -vp / g.cell_volume() * dwdt;
            let fd = (b[cc] - a[cc]) / h;
            worst = worst.max((fd - exact).abs());
            scale = scale.max(exact.abs());
        });
        out.measured.push(Measured::value("deps_dt_rel_error", worst / scale));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// 3. Packed beds.

/// A frozen body-centred cubic bed (voidage 0.45, no overlaps) in a column
/// periodic across, inflow below, outflow above, no gravity. Returns the
/// pressure gradient in the bed interior, the bed voidage seen by the
/// particles, and the gas step's seconds.
fn packed_bed_dpdz(model: DragModel, u_s: f64) -> Result<(f64, f64), String> {
    let d = 0.85e-3;
    let phi_target: f64 = 0.55;
    let a = d * (2.0 * PI / 6.0 / phi_target).cbrt();
    let (nxy, nz_bed, nz_free) = (3usize, 24usize, 4usize);
    let lxy = nxy as f64 * a;
    let h_z = 0.5 * a;
    let nz = 2 * nz_bed + 2 * 2 * nz_free;
    let z0 = 2.0 * nz_free as f64 * h_z;
    let mut xs = Vec::new();
    for k in 0..nz_bed {
        for j in 0..nxy {
            for i in 0..nxy {
                let base = [(i as f64 + 0.25) * a, (j as f64 + 0.25) * a, z0 + (k as f64 + 0.25) * a];
                xs.push(base);
                xs.push([base[0] + 0.5 * a, base[1] + 0.5 * a, base[2] + 0.5 * a]);
            }
        }
    }
    let lz = nz as f64 * h_z;
    let dt_gas = 1e-4;
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt_gas:e}\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
         [gas]\ncells = [{nxy}, {nxy}, {nz}]\nextent = [{lxy:e}, {lxy:e}, {lz:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\npressure_tolerance = 1e-12\n\
         walls = {{ default = \"no_slip\", x_lo = \"periodic\", x_hi = \"periodic\", y_lo = \"periodic\", y_hi = \"periodic\" }}\n\
         [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{lxy:e}, {lxy:e}]\nvelocity = {u_s}\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{lxy:e}, {lxy:e}]\npressure = 0.0\n\
         [coupling]\ndrag = {{ model = \"{}\" }}\nsub_steps = 1\nkernel_half_width = 1.5\n",
        particle_list(&xs, None, d, true),
        model.name()
    );
    let mut sim = build(&text)?;
    for _ in 0..300 {
        sim.step().map_err(e2s)?;
    }
    let gas = sim.gas.as_ref().unwrap();
    let g = &gas.grid;
    let k1 = (z0 / h_z) as isize + 8;
    let k2 = k1 + 2 * nz_bed as isize - 16;
    let mut dp = 0.0;
    for j in 0..nxy as isize {
        for i in 0..nxy as isize {
            dp += gas.p[g.idx(i, j, k1)] - gas.p[g.idx(i, j, k2)];
        }
    }
    let dpdz = dp / (nxy * nxy) as f64 / ((k2 - k1) as f64 * h_z);
    // The bed voidage where the gradient is measured (cells k1..k2).
    let (mut se, mut ne) = (0.0, 0.0);
    g.for_each_cell(|_, _, k, c| {
        if k >= k1 && k < k2 {
            se += gas.eps[c];
            ne += 1.0;
        }
    });
    let eps = se / ne;
    Ok((dpdz, eps))
}

fn packed_bed(ctx: &CheckContext, model: DragModel) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let d = 0.85e-3;
    let mut csv = String::from("U_m_s,dpdz_code_Pa_m,dpdz_law_Pa_m,dpdz_ergun_Pa_m,eps\n");
    let mut pts: [Vec<(f64, f64)>; 3] = Default::default();
    for (q, u_s) in [0.05, 0.1, 0.2, 0.4, 0.8].into_iter().enumerate() {
        let (dpdz, eps) = packed_bed_dpdz(model, u_s)?;
        let phi = 1.0 - eps;
        let re = RHO * u_s * d / MU;
        let f = model.f(DragInput { eps, re });
        let law = 18.0 * MU * phi * f * u_s / (eps * d * d);
        let ergun = 150.0 * phi * phi * MU * u_s / (eps.powi(3) * d * d) + 1.75 * phi * RHO * u_s * u_s / (eps.powi(3) * d);
        let _ = writeln!(csv, "{u_s},{dpdz:.6e},{law:.6e},{ergun:.6e},{eps:.6}");
        for (p, v) in pts.iter_mut().zip([dpdz, law, ergun]) {
            p.push((u_s, v));
        }
        out.measured.push(Measured::against(
            format!("dpdz_vs_law_u{q}"),
            dpdz,
            law,
            format!(
                "-dp/dz = 18 mu phi F U/(eps d^2) with {} at eps = {eps:.4}, U = {u_s} m/s",
                model.name()
            ),
        ));
        out.measured.push(Measured::against(
            format!("dpdz_vs_ergun_u{q}"),
            dpdz,
            ergun,
            format!("Ergun (1952) at eps = {eps:.4}, U = {u_s} m/s"),
        ));
    }
    let path = ctx.out.join(format!("packed_bed_{}.csv", model.name()));
    std::fs::write(&path, csv).map_err(e2s)?;
    out.artifacts.push(path);
    let [code, law, ergun] = pts;
    let plot = Plot::new(
        format!("Packed bed (0.85 mm, phi 0.55): pressure gradient, {}", model.name()),
        "superficial velocity U [m/s]",
        "-dp/dz [Pa/m]",
    )
    .log_log()
    .with(Series::new("cfddem", code, Style::Markers))
    .with(Series::new(format!("{} law", model.name()), law, Style::Dashed))
    .with(Series::new("Ergun (1952)", ergun, Style::Line));
    let svg = ctx.out.join(format!("packed_bed_{}.svg", model.name()));
    plot.write(&svg).map_err(e2s)?;
    out.artifacts.push(svg);
    Ok(out)
}

// ---------------------------------------------------------------------------
// 5–6. Homogeneous fixed-bed reactor and dilution.

struct Reactor {
    w_out: f64,
    /// `sum_p K_p V_p / (A U)` from the code's own k_mt per particle.
    exponent: f64,
    species_rel_residual: f64,
    exchange_rel_residual: f64,
    /// Fraction of the particles drawn active.
    active_fraction: f64,
}

/// Frozen particles on a cubic lattice at solid fraction 0.05 in a column
/// periodic across, uniform inflow of w = 1, first-order reaction.
fn reactor_run(k_r: f64, active_fraction: f64) -> Result<Reactor, String> {
    let d = 0.85e-3;
    let phi: f64 = 0.05;
    let s = d * (PI / 6.0 / phi).cbrt();
    let (nxy, layers) = (2usize, 32usize);
    let lxy = nxy as f64 * s;
    let h_z = 0.5 * s;
    let free = 10usize; // cells below and above the bed
    let nz = 2 * layers + 2 * free;
    let z0 = free as f64 * h_z;
    let mut xs = Vec::new();
    for k in 0..layers {
        for j in 0..nxy {
            for i in 0..nxy {
                xs.push([(i as f64 + 0.5) * s, (j as f64 + 0.5) * s, z0 + (k as f64 + 0.5) * s]);
            }
        }
    }
    let lz = nz as f64 * h_z;
    let u_s = 1.0;
    let dt_gas = 4e-4;
    let text = format!(
        "[simulation]\nduration = 1.0\nseed = 3\n[particles]\ndt = {dt_gas:e}\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
         [gas]\ncells = [{nxy}, {nxy}, {nz}]\nextent = [{lxy:e}, {lxy:e}, {lz:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\npressure_tolerance = 1e-12\nbudgets = true\n\
         walls = {{ default = \"no_slip\", x_lo = \"periodic\", x_hi = \"periodic\", y_lo = \"periodic\", y_hi = \"periodic\" }}\n\
         [[gas.species]]\nname = \"reactant\"\nd_ab = {D_AB}\ninitial = 1.0\n\
         [[gas.species]]\nname = \"tracer\"\nd_ab = {D_AB}\ninitial = 1.0\n\
         [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{lxy:e}, {lxy:e}]\nvelocity = {u_s}\nspecies = {{ reactant = 1.0, tracer = 1.0 }}\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{lxy:e}, {lxy:e}]\npressure = 0.0\n\
         [coupling]\nsub_steps = 1\nkernel_half_width = 1.5\nbudgets = true\nactive_fraction = {active_fraction}\n\
         [[coupling.reactions]]\nspecies = \"reactant\"\nk_r = {k_r}\n",
        particle_list(&xs, None, d, true),
    );
    let mut sim = build(&text)?;
    {
        let gas = sim.gas.as_mut().unwrap();
        gas.params.species.rel_tol = 1e-14;
    }
    // Five residence times.
    let steps = (5.0 * lz / u_s / dt_gas).ceil() as usize;
    let mut species_res: f64 = 0.0;
    let mut exch_res: f64 = 0.0;
    for _ in 0..steps {
        let (c, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        c.map(gas, dem).map_err(e2s)?;
        let info = gas.step().map_err(e2s)?;
        c.forces(gas, dem);
        for b in &info.budget.as_ref().unwrap().species {
            species_res = species_res.max(b.relative);
        }
        let r = &c.last;
        let scale = r.species_gas[0].abs().max(1e-300);
        exch_res = exch_res.max((r.species_gas[0] - r.species_particles[0]).abs() / scale);
    }
    let gas = sim.gas.as_ref().unwrap();
    let g = &gas.grid;
    // Mixing-cup outlet value: flux-weighted over the top faces.
    let (mut num, mut den) = (0.0, 0.0);
    for j in 0..nxy as isize {
        for i in 0..nxy as isize {
            let c = g.idx(i, j, nz as isize - 1);
            let f = gas.u[2][c + g.stride(2)];
            num += f * gas.species[0].w[c];
            den += f;
        }
    }
    let c = sim.coupling.as_ref().unwrap();
    let p = &sim.dem.as_ref().unwrap().particles;
    let mut ex = 0.0;
    for i in 0..p.len() {
        let dd = 2.0 * p.radius[i];
        let av = 6.0 / dd;
        let kmt = c.diag.k_mt[0][i];
        let kr = if p.active[i] { k_r } else { 0.0 };
        let kk = if kr > 0.0 { 1.0 / (1.0 / (kmt * av) + 1.0 / kr) } else { 0.0 };
        ex += kk * PI * dd.powi(3) / 6.0;
    }
    ex /= lxy * lxy * u_s;
    let active = p.active.iter().filter(|&&a| a).count() as f64 / p.len() as f64;
    Ok(Reactor {
        active_fraction: active,
        w_out: num / den,
        exponent: ex,
        species_rel_residual: species_res,
        exchange_rel_residual: exch_res,
    })
}

fn reactor(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let mut csv = String::from("k_r,w_out_code,w_out_exact,Da\n");
    let mut species_res: f64 = 0.0;
    let mut exch_res: f64 = 0.0;
    let (mut code, mut theory) = (Vec::new(), Vec::new());
    for k_r in [10.0, 100.0, 1000.0] {
        let r = reactor_run(k_r, 1.0)?;
        let exact = (-r.exponent).exp();
        let _ = writeln!(csv, "{k_r},{:.8e},{exact:.8e},{:.6}", r.w_out, r.exponent);
        code.push((k_r, 1.0 - r.w_out));
        theory.push((k_r, 1.0 - exact));
        out.measured.push(Measured::against(
            format!("conversion_kr{k_r}"),
            1.0 - r.w_out,
            1.0 - exact,
            "1 - exp(-K Phi/U), 1/K = 1/(k_mt a_v) + 1/k_r, the code's own k_mt per particle",
        ));
        species_res = species_res.max(r.species_rel_residual);
        exch_res = exch_res.max(r.exchange_rel_residual);
    }
    out.measured.push(Measured::value("species_budget_rel_residual_max", species_res));
    out.measured.push(Measured::value("exchange_rel_residual_max", exch_res));
    let path = ctx.out.join("reactor.csv");
    std::fs::write(&path, csv).map_err(e2s)?;
    out.artifacts.push(path);
    let plot = Plot::new(
        "Fixed-bed reactor (phi 0.05, 0.85 mm): conversion against k_r",
        "rate constant k_r [1/s]",
        "conversion 1 - w_out [-]",
    )
    .log_log()
    .with(Series::new("cfddem", code, Style::Markers))
    .with(Series::new("1 - exp(-K Phi / U)", theory, Style::Dashed));
    let svg = ctx.out.join("reactor_conversion.svg");
    plot.write(&svg).map_err(e2s)?;
    out.artifacts.push(svg);
    Ok(out)
}

fn dilution(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    // Kinetic regime (k_r << a_v k_mt): half inert at k_r equals all active at k_r/2.
    let half = reactor_run(10.0, 0.5)?;
    let all = reactor_run(5.0, 1.0)?;
    out.measured.push(Measured::against(
        "conversion_half_inert_kr10",
        1.0 - half.w_out,
        1.0 - (-half.exponent).exp(),
        "exact 1D with the drawn active particles",
    ));
    out.measured.push(Measured::against(
        "ln_w_ratio_half_inert_vs_all_active_half_kr",
        half.w_out.ln() / all.w_out.ln(),
        half.exponent / all.exponent,
        "ratio of the exact exponents (drawn active fraction and series resistances)",
    ));
    out.measured.push(Measured::value("active_fraction_drawn", half.active_fraction));
    Ok(out)
}

// ---------------------------------------------------------------------------
// 7. Momentum budget in a periodic box, and thread independence.

struct Budget {
    worst: f64,
    drag_worst: f64,
    pressure_worst: f64,
    /// Largest `|boundary + wall impulse|` relative to the budget's scale
    /// (the walled channel only): what the budget would miss without them.
    boundary_min: f64,
    /// Largest wall impulse on the beads over one gas step relative to the
    /// budget's scale: that they did hit the walls.
    wall_share_max: f64,
    state: Vec<f64>,
}

/// 24 glass beads at random velocities (up to 0.5 m/s) in a 10 mm box of
/// air, 20 gas steps of 10 DEM sub-steps. `walled = false`: fully
/// periodic, the total momentum changes only by gravity. `walled = true`:
/// a channel with no-slip gas walls in x and y, a 0.3 m/s inflow at the
/// bottom and a pressure outlet at the top, DEM walls all round (friction
/// 0.3) that the beads hit: the change adds the gas's boundary impulse
/// (wall shear, inflow and outflow momentum fluxes), the pressure on the
/// end cells and the walls' impulse on the beads.
fn momentum_run(walled: bool) -> Result<Budget, String> {
    let d: f64 = 0.85e-3;
    let l = 0.01;
    let mut rng = crate::rng::Rng::new(11);
    let mut xs: Vec<[f64; 3]> = Vec::new();
    while xs.len() < 24 {
        let x = [
            rng.range(0.1 * l, 0.9 * l),
            rng.range(0.1 * l, 0.9 * l),
            rng.range(0.1 * l, 0.9 * l),
        ];
        if xs
            .iter()
            .all(|y| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>() > (1.5 * d).powi(2))
        {
            xs.push(x);
        }
    }
    let vs: Vec<[f64; 3]> = (0..xs.len())
        .map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)])
        .collect();
    let dt_gas = 2e-4;
    let dt = dt_gas / 10.0;
    let m = RHO_P * PI * d.powi(3) / 6.0;
    let (dem_walls, gas_walls) = if walled {
        let wall_law = soft_contact(m, dt)
            .replace("contact =", "wall_contact =")
            .replace("mu = 0.0", "mu = 0.3");
        (
            format!("{wall_law}walls = [{{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [{l}, {l}, {l}] }}]\n"),
            format!(
                "walls = {{ default = \"no_slip\" }}\n\
                 [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\nvelocity = 0.3\n\
                 [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\npressure = 0.0\n"
            ),
        )
    } else {
        (String::new(), "walls = { default = \"periodic\" }\n".to_string())
    };
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, -9.81]\n{}{dem_walls}{}\
         [gas]\ncells = [6, 6, 6]\nextent = [{l}, {l}, {l}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\ngravity = [0.0, 0.0, -9.81]\npressure_tolerance = 1e-13\nbudgets = true\n\
         {gas_walls}\
         [coupling]\nsub_steps = 10\nkernel_half_width = 1.5\nbudgets = true\n",
        soft_contact(m, dt),
        particle_list(&xs, Some(&vs), d, false),
    );
    let mut sim = build(&text)?;
    sim.gas.as_mut().unwrap().params.momentum.rel_tol = 1e-15;
    let particle_momentum = |dem: &crate::dem::Dem| -> [f64; 3] {
        let p = &dem.particles;
        std::array::from_fn(|dd| (0..p.len()).map(|i| p.mass[i] * p.v[i][dd] + 0.5 * dem.dt * p.f[i][dd]).sum())
    };
    let mut worst: f64 = 0.0;
    let mut drag_worst: f64 = 0.0;
    let mut pressure_worst: f64 = 0.0;
    let mut boundary_min = f64::INFINITY;
    let mut wall_share_max: f64 = 0.0;
    for _ in 0..20 {
        let before_p = particle_momentum(sim.dem.as_ref().unwrap());
        let before_w = sim.dem.as_ref().unwrap().wall_impulse;
        sim.step().map_err(e2s)?;
        let gas = sim.gas.as_ref().unwrap();
        let dem = sim.dem.as_ref().unwrap();
        let after_p = particle_momentum(dem);
        let m_p: f64 = dem.particles.mass.iter().sum();
        let r = &sim.coupling.as_ref().unwrap().last;
        let b = sim
            .last_gas
            .as_ref()
            .and_then(|i| i.budget.as_ref())
            .ok_or("no gas budget")?
            .momentum
            .clone();
        // One scale for the three components: the largest term of any.
        let mut scale: f64 = 1e-300;
        let mut resid = [0.0; 3];
        let mut outer = [0.0; 3];
        let mut wall_max: f64 = 0.0;
        for dd in 0..3 {
            let grav = b.gravity[dd] + dt_gas * gas.params.gravity[dd] * m_p;
            let walls = dem.wall_impulse[dd] - before_w[dd];
            wall_max = wall_max.max(walls.abs());
            outer[dd] = b.boundary[dd] + b.pressure_walls[dd] + walls;
            let change = (b.after[dd] + after_p[dd]) - (b.before[dd] + before_p[dd]);
            resid[dd] = change - grav - outer[dd];
            for v in [
                b.after[dd],
                after_p[dd],
                grav,
                r.drag_gas[dd],
                b.boundary[dd],
                b.pressure_walls[dd],
                walls,
            ] {
                scale = scale.max(v.abs());
            }
            drag_worst = drag_worst.max((r.drag_gas[dd] - r.drag_particles[dd]).abs() / r.drag_gas[dd].abs().max(1e-300));
            let pscale = r.pressure_gas[dd].abs().max(r.pressure_particles[dd].abs()).max(1e-300);
            pressure_worst = pressure_worst.max((r.pressure_gas[dd] + r.pressure_particles[dd] - r.pressure_boundary[dd]).abs() / pscale);
        }
        worst = resid.iter().fold(worst, |w, r| w.max(r.abs() / scale));
        boundary_min = boundary_min.min(outer.iter().fold(0.0f64, |a, v| a.max(v.abs())) / scale);
        wall_share_max = wall_share_max.max(wall_max / scale);
    }
    let gas = sim.gas.as_ref().unwrap();
    let dem = sim.dem.as_ref().unwrap();
    let mut state: Vec<f64> = gas.u.iter().flatten().copied().collect();
    state.extend(gas.p.iter());
    for i in 0..dem.particles.len() {
        state.extend(dem.particles.x[i].iter());
        state.extend(dem.particles.v[i].iter());
    }
    Ok(Budget {
        worst,
        drag_worst,
        pressure_worst,
        boundary_min,
        wall_share_max,
        state,
    })
}

fn momentum_budget(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let pool = |n: usize| rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(e2s);
    let one = pool(1)?.install(|| momentum_run(false))?;
    let two = pool(2)?.install(|| momentum_run(false))?;
    let differ = one.state.iter().zip(&two.state).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    out.measured.push(Measured::value("total_momentum_rel_residual_max", one.worst));
    out.measured.push(Measured::value("drag_exchange_rel_residual_max", one.drag_worst));
    out.measured
        .push(Measured::value("pressure_pair_rel_residual_max", one.pressure_worst));
    out.measured
        .push(Measured::value("state_values_differing_1_vs_2_threads", differ as f64));
    let walled = momentum_run(true)?;
    out.measured
        .push(Measured::value("walled_total_momentum_rel_residual_max", walled.worst));
    out.measured
        .push(Measured::value("walled_pressure_pair_rel_residual_max", walled.pressure_worst));
    out.measured
        .push(Measured::value("walled_boundary_and_wall_share_min", walled.boundary_min));
    out.measured
        .push(Measured::value("walled_wall_impulse_share_max", walled.wall_share_max));
    Ok(out)
}

// ---------------------------------------------------------------------------
// 8. Coarse kernel: cells smaller than the particles.

fn coarse_kernel(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let d = 0.85e-3;
    let h = 1.0 * d; // cells of one diameter
    let n = 12usize;
    let l = n as f64 * h;
    // A jittered cubic lattice at solid fraction ~0.3 filling the box.
    let s = d * (PI / 6.0 / 0.3f64).cbrt();
    let mut rng = crate::rng::Rng::new(5);
    let mut xs = Vec::new();
    let m = ((l - d) / s).floor() as usize + 1;
    let room = 0.5 * (s - d);
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let c = |q: usize| 0.5 * d + q as f64 * s;
                xs.push([
                    c(i) + rng.range(-room, room).min(l - 0.5 * d - c(i)).max(0.5 * d - c(i)),
                    c(j) + rng.range(-room, room).min(l - 0.5 * d - c(j)).max(0.5 * d - c(j)),
                    c(k) + rng.range(-room, room).min(l - 0.5 * d - c(k)).max(0.5 * d - c(k)),
                ]);
            }
        }
    }
    let dt = 5e-6;
    for method in ["centroid", "kernel"] {
        let text = format!(
            "[simulation]\nduration = 1e-4\n[particles]\ndt = {dt:e}\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
             [gas]\ncells = [{n}, {n}, {n}]\nextent = [{l:e}, {l:e}, {l:e}]\nrho = {RHO}\nmu = {MU}\ndt = 5e-5\nwalls = {{ default = \"no_slip\" }}\n\
             [coupling]\nsub_steps = 10\nmethod = \"{method}\"\nkernel_half_width = 1.5\nvoidage_floor = 0.001\n",
            particle_list(&xs, None, d, true),
        );
        let sim = build(&text)?;
        let gas = sim.gas.as_ref().unwrap();
        let c: &Coupling = sim.coupling.as_ref().unwrap();
        let g = &gas.grid;
        // Statistics over the cells at least two cells from the walls.
        let (mut sum, mut sum2, mut cnt, mut mn) = (0.0, 0.0, 0.0, f64::INFINITY);
        // Raw voidage before the floor: 1 - deposited phi (recompute from eps where unfloored).
        g.for_each_cell(|i, j, k, cc| {
            let inner = [i, j, k].iter().all(|&q| q >= 2 && q < n as isize - 2);
            if inner {
                let e = gas.eps[cc];
                sum += e;
                sum2 += e * e;
                cnt += 1.0;
                mn = mn.min(e);
            }
        });
        let mean = sum / cnt;
        let std = (sum2 / cnt - mean * mean).max(0.0).sqrt();
        out.measured.push(Measured::value(format!("{method}_eps_std"), std));
        out.measured.push(Measured::value(format!("{method}_eps_min"), mn));
        let vol_err = (c.last.deposited_volume - c.last.particle_volume).abs() / c.last.particle_volume;
        out.measured.push(Measured::value(format!("{method}_volume_rel_error"), vol_err));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// 4. Minimum fluidisation (full tier).

/// 10,000 glass beads (0.85 mm) poured into a 20 x 20 mm column, settled for
/// 0.15 s, then a slowly rising inflow (0 to 1.6 m/s over 0.6 s): the bed
/// pressure drop against U, its plateau against the bed weight per area,
/// and U_mf (where the fixed-bed branch reaches the weight) against Ergun at
/// the settled voidage and against the Wen & Yu (1966) correlation.
/// The held inflows of `min_fluidisation`: (U over Ergun's U_mf, hold time
/// in s). One hold at 2 U_mf: its 1 s window holds about five of the bed's
/// slug cycles (0.2 s each at 1.5 and 2.5 U_mf, 2026-12-15).
const HOLDS: &[(f64, f64)] = &[(2.0, 1.05)];
/// The start of each hold left out of its averages (the bed's response to
/// the end of the ramp), s.
const HOLD_SKIP: f64 = 0.05;
/// Batches for the standard error of a hold's mean pressure drop.
const HOLD_BATCHES: usize = 5;

/// One held inflow of `min_fluidisation`: time means over its window, Pa
/// (forces per column area).
struct HoldResult {
    u: f64,
    dp_mean: f64,
    se: f64,
    /// The gas's force on the particles less the gas column's buoyancy.
    fluid: f64,
    /// The walls' z force on the particles.
    wall: f64,
    /// The particles' z momentum change over the window over its length.
    dmom: f64,
    t_win: f64,
    /// (time, pressure drop) every millisecond of the hold.
    series: Vec<(f64, f64)>,
}

/// Gas cells along z of coupling/min_fluidisation (80 mm column): 1.25 mm,
/// half the riser's 2.5 mm. On 2.5 mm cells the floor kept 4.3 % of the
/// weight under the held inflow and the plateau sat 5.2 % below it; on
/// 1.25 mm cells 2.7 % and 2.5 % (2026-12-15). What the floor keeps is a
/// discretisation error of the cells next to the inflow
/// (stability/wp_substeps_stiffness, `floor_share_refinement_excess_se`), so the
/// check runs on the finer cells (13 min at 2 threads).
const MF_NZ: usize = 64;

fn min_fluidisation(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let (d, n, l, lz) = (0.85e-3f64, 10_000usize, 0.02f64, 0.08f64);
    // Cells of 2.5 mm (about 3 d) across, as in the riser; 1.25 mm along z
    // (`MF_NZ`).
    let nc = (l / 2.5e-3).round() as usize;
    let text = format!(
        "[simulation]\nduration = 1.0\nseed = 2\n[particles]\ndt = 5e-6\ngravity = [0.0, 0.0, -9.81]\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.96, e_t = 0.33, mu = 0.15 }}\n\
         wall_contact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.86, e_t = 0.33, mu = 0.0 }}\n\
         walls = [{{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [{l}, {l}, {lz}] }}]\n\
         [[particles.init]]\nkind = \"lattice\"\nmin = [0.0, 0.0, 0.0]\nmax = [{l}, {l}, {lz}]\nspacing = 1.0e-3\ndiameter = {d:e}\njitter = 0.5\ncount = {n}\n\
         [gas]\ncells = [{nc}, {nc}, {MF_NZ}]\nextent = [{l}, {l}, {lz}]\nrho = {RHO}\nmu = {MU}\ndt = 5e-5\ngravity = [0.0, 0.0, -9.81]\n\
         walls = {{ default = \"free_slip\" }}\n\
         [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\nsuperficial_velocity = 0.0\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\npressure = 0.0\n\
         [coupling]\nsub_steps = 10\nkernel_half_width = 1.5\nbudgets = true\n"
    );
    let mut sim = build(&text)?;
    if sim.dem.as_ref().unwrap().particles.len() != n {
        return Err("the lattice did not hold the particles".into());
    }
    let dt = 5e-5;
    let (t_settle, t_ramp, u_max) = (0.15, 0.6, 1.6);
    let set_u = |sim: &mut Simulation, u: f64| {
        let gas = sim.gas.as_mut().unwrap();
        if let crate::grid::PatchKind::Inflow { velocity, .. } = &mut gas.bc.patches[0].kind {
            *velocity = u;
        }
    };
    let n_settle = (t_settle / dt) as usize;
    for _ in 0..n_settle {
        sim.step().map_err(e2s)?;
    }
    // Settled bed: height from the highest particle tops, voidage.
    let p = &sim.dem.as_ref().unwrap().particles;
    let mut tops: Vec<f64> = p.x.iter().map(|x| x[2] + 0.5 * d).collect();
    tops.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let h_bed = tops[tops.len() - n / 100]; // ignore the 1 % highest
    let vol_p: f64 = p.radius.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
    let eps_bed = 1.0 - vol_p / (l * l * h_bed);
    // Ergun's reference voidage: the bed's interior.
    let eps_interior = crate::verify::interior_voidage(p, l * l, h_bed, d);
    let m_p: f64 = p.mass.iter().sum();
    let weight = m_p * 9.81 * (1.0 - RHO / RHO_P) / (l * l);
    // The settled voidage per cell ring (wall cells against the core), for the report.
    let mut rings = String::from("ring,mean_cell_voidage\n");
    {
        let gas = sim.gas.as_ref().unwrap();
        let g = &gas.grid;
        let kb = (0.8 * h_bed / g.h[2]) as isize;
        let (mut wall, mut nw, mut core, mut ncore) = (0.0, 0.0, 0.0, 0.0);
        g.for_each_cell(|i, j, k, c| {
            if k >= 1 && k < kb {
                let core_cell = |q: isize| q >= 1 && q < nc as isize - 1;
                if core_cell(i) && core_cell(j) {
                    core += gas.eps[c];
                    ncore += 1.0;
                } else {
                    wall += gas.eps[c];
                    nw += 1.0;
                }
            }
        });
        let _ = writeln!(
            rings,
            "wall,{:.4}\ncore,{:.4}\nbed_from_height,{eps_bed:.4}\nbed_interior,{eps_interior:.4}",
            wall / nw,
            core / ncore
        );
    }
    std::fs::write(ctx.out.join("min_fluidisation_voidage.csv"), &rings).map_err(e2s)?;
    // The inflow rises at u_max / t_ramp (m/s per s) and stops at each
    // held velocity (a multiple of Ergun's U_mf, fixed before the run) for
    // its hold time; the pressure drop is averaged over each hold after its
    // first HOLD_SKIP seconds.
    let rate = u_max / t_ramp;
    let mean_p = crate::verify::plane_mean_pressure;
    // Bed pressure drop (crate::verify::bed_pressure_drop): the gas's whole
    // force on the bed (dp_vs_fluid_force_on_bed measures it); the
    // extrapolation to the inlet face, kept for comparison in the CSVs,
    // counted the bottom half cell twice (+14 % in the fluidised bed,
    // 2026-12-15).
    let bed_dp = |sim: &Simulation| crate::verify::bed_pressure_drop(sim.gas.as_ref().unwrap());
    let face_dp = |sim: &Simulation| {
        let gas = sim.gas.as_ref().unwrap();
        1.5 * mean_p(gas, 0) - 0.5 * mean_p(gas, 1) - RHO * 9.81 * lz
    };
    // The particles' z momentum as the leapfrog carries it, m v + (dt/2) f.
    let momentum_z = |sim: &Simulation| {
        let dem = sim.dem.as_ref().unwrap();
        let p = &dem.particles;
        (0..p.len()).map(|i| p.mass[i] * p.v[i][2] + 0.5 * dem.dt * p.f[i][2]).sum::<f64>()
    };
    let u_ergun = crate::verify::ergun_u_mf(eps_interior, d, RHO, MU, RHO_P, 9.81);
    let vol_solid: f64 = vol_p;
    let mut samples: Vec<(f64, f64)> = Vec::new();
    let mut csv = String::from("U_m_s,dp_bed_Pa,dp_extrapolated_to_inlet_face_Pa\n");
    let mut hold_csv = String::from(
        "hold,t_s,U_m_s,dp_bed_Pa,dp_extrapolated_to_inlet_face_Pa,p0_Pa,p1_Pa,fluid_impulse_z_Ns,wall_impulse_z_Ns,particle_momentum_z_Ns,beads_on_floor,beads_on_lid,top_99_m\n",
    );
    let mut holds: Vec<HoldResult> = Vec::new();
    let mut u = 0.0;
    let mut step_no = 0usize;
    for (h, &(factor, t_hold)) in HOLDS.iter().enumerate() {
        let u_hold = factor * u_ergun;
        // Ramp to u_hold.
        while u < u_hold - 1e-12 {
            u = (u + rate * dt).min(u_hold);
            set_u(&mut sim, u);
            sim.step().map_err(e2s)?;
            step_no += 1;
            if step_no.is_multiple_of(20) {
                let dp = bed_dp(&sim);
                samples.push((u, dp));
                let _ = writeln!(csv, "{u:.5},{dp:.4},{:.4}", face_dp(&sim));
            }
        }
        // Hold: time means over the window.
        let n_hold = (t_hold / dt).round() as usize;
        let n_skip = (HOLD_SKIP / dt).round() as usize;
        let mut dps = Vec::with_capacity(n_hold - n_skip);
        let mut j_fluid = 0.0;
        let mut j_wall0 = sim.dem.as_ref().unwrap().wall_impulse[2];
        let mut p0_mom = momentum_z(&sim);
        let mut series = Vec::new();
        for s in 0..n_hold {
            if s == n_skip {
                j_wall0 = sim.dem.as_ref().unwrap().wall_impulse[2];
                p0_mom = momentum_z(&sim);
                j_fluid = 0.0;
            }
            sim.step().map_err(e2s)?;
            step_no += 1;
            let r = &sim.coupling.as_ref().unwrap().last;
            j_fluid += r.drag_particles[2] + r.pressure_particles[2];
            let dp = bed_dp(&sim);
            if s >= n_skip {
                dps.push(dp);
            }
            if s % 20 == 19 {
                series.push((sim.time, dp));
            }
            if s % 20 == 19 {
                let gas = sim.gas.as_ref().unwrap();
                let dem = sim.dem.as_ref().unwrap();
                let p = &dem.particles;
                let floor = (0..p.len()).filter(|&i| p.x[i][2] < p.radius[i]).count();
                let lid = (0..p.len()).filter(|&i| p.x[i][2] + p.radius[i] > lz).count();
                let mut tops: Vec<f64> = (0..p.len()).map(|i| p.x[i][2] + p.radius[i]).collect();
                tops.sort_by(|a, b| a.partial_cmp(b).unwrap());
                let _ = writeln!(
                    hold_csv,
                    "{h},{:.5},{u:.5},{dp:.4},{:.4},{:.4},{:.4},{j_fluid:.6e},{:.6e},{:.6e},{floor},{lid},{:.5}",
                    sim.time,
                    face_dp(&sim),
                    mean_p(gas, 0),
                    mean_p(gas, 1),
                    dem.wall_impulse[2] - j_wall0,
                    momentum_z(&sim),
                    tops[tops.len() - n / 100]
                );
            }
        }
        let t_win = dps.len() as f64 * dt;
        let dp_mean = dps.iter().sum::<f64>() / dps.len() as f64;
        // Its standard error from batch means in time order (the samples of
        // a bubbling bed are correlated over tens of milliseconds).
        let nb = HOLD_BATCHES;
        let per = dps.len() / nb;
        let batches: Vec<f64> = (0..nb)
            .map(|b| dps[b * per..(b + 1) * per].iter().sum::<f64>() / per as f64)
            .collect();
        let bm = batches.iter().sum::<f64>() / nb as f64;
        let var = batches.iter().map(|x| (x - bm).powi(2)).sum::<f64>() / (nb as f64 - 1.0);
        let wall = sim.dem.as_ref().unwrap().wall_impulse[2] - j_wall0;
        let dmom = momentum_z(&sim) - p0_mom;
        // The particles' z balance over the window, per area (Pa): the
        // gas's force (drag and pressure gradient, less the buoyancy of the
        // gas column) = buoyant weight + momentum change - wall force.
        let area = l * l;
        let fluid = j_fluid / t_win / area - RHO * 9.81 * vol_solid / area;
        let h = HoldResult {
            u: u_hold,
            dp_mean,
            se: (var / nb as f64).sqrt(),
            fluid,
            wall: wall / t_win / area,
            dmom: dmom / t_win / area,
            t_win,
            series,
        };
        eprintln!(
            "min_fluidisation hold {} U = {:.4} m/s: dp {:.2} Pa (s.e. {:.2}), fluid force {:.2} Pa, wall {:.2} Pa, d(momentum)/dt {:.2} Pa, weight {:.2} Pa, particle balance residual {:.3e} Pa",
            HOLDS[holds.len()].0,
            h.u,
            h.dp_mean,
            h.se,
            h.fluid,
            h.wall,
            h.dmom,
            weight,
            h.fluid + h.wall - h.dmom - weight
        );
        holds.push(h);
    }
    // Fixed-bed branch: least squares dp = a U + b U^2 over the samples before
    // dp first reaches 0.7 W/A (later ones are the fluidised bed, whose
    // swings can dip below it too), solved for dp = W/A.
    let (mut s22, mut s23, mut s33, mut s2y, mut s3y) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let n_fixed = samples.iter().position(|s| s.1 >= 0.7 * weight).unwrap_or(samples.len());
    for &(u, dp) in &samples[..n_fixed] {
        s22 += u * u;
        s23 += u * u * u;
        s33 += u * u * u * u;
        s2y += u * dp;
        s3y += u * u * dp;
    }
    let det = s22 * s33 - s23 * s23;
    let a = (s2y * s33 - s3y * s23) / det;
    let b = (s22 * s3y - s23 * s2y) / det;
    let u_mf = if b.abs() > 1e-12 {
        (-a + (a * a + 4.0 * b * weight).sqrt()) / (2.0 * b)
    } else {
        weight / a
    };
    let ar = RHO * (RHO_P - RHO) * 9.81 * d.powi(3) / (MU * MU);
    let u_wen_yu = ((33.7f64 * 33.7 + 0.0408 * ar).sqrt() - 33.7) * MU / (RHO * d);
    // The plateau: the held inflow (the last hold).
    let hold = holds.last().ok_or("no hold")?;
    out.measured
        .push(Measured::value("dp_plateau_rel_standard_error", hold.se / weight));
    out.measured.push(Measured::against(
        "dp_plateau",
        hold.dp_mean,
        weight,
        "bed weight per area, N m_p g (1 - rho/rho_p) / A",
    ));
    out.measured.push(Measured::against(
        "dp_vs_fluid_force_on_bed",
        hold.dp_mean,
        hold.fluid,
        "the gas's force on the particles (drag and pressure gradient, less the gas column's buoyancy) per area over the window",
    ));
    out.measured.push(Measured::against(
        "u_mf_vs_ergun",
        u_mf,
        u_ergun,
        format!("Ergun at the settled bed's interior voidage {eps_interior:.3}"),
    ));
    out.measured.push(Measured::against(
        "u_mf_vs_wen_yu",
        u_mf,
        u_wen_yu,
        "Wen & Yu (1966): Re_mf = sqrt(33.7^2 + 0.0408 Ar) - 33.7",
    ));
    out.measured
        .push(Measured::value("wall_force_rel_weight", hold.wall.abs() / weight));
    out.measured.push(Measured::value(
        "particle_balance_rel_residual",
        (hold.fluid + hold.wall - hold.dmom - weight).abs() / weight,
    ));
    let mut hold_summary = String::from(
        "U_over_Umf_ergun,U_m_s,window_s,dp_mean_Pa,dp_standard_error_Pa,fluid_force_Pa,wall_force_Pa,momentum_change_Pa,weight_Pa\n",
    );
    for (k, h) in holds.iter().enumerate() {
        let _ = writeln!(
            hold_summary,
            "{},{:.5},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{weight:.3}",
            HOLDS[k].0, h.u, h.t_win, h.dp_mean, h.se, h.fluid, h.wall, h.dmom
        );
    }
    let path = ctx.out.join("min_fluidisation_holds.csv");
    std::fs::write(&path, &hold_summary).map_err(e2s)?;
    out.artifacts.push(path);
    let path = ctx.out.join("min_fluidisation_hold_series.csv");
    std::fs::write(&path, &hold_csv).map_err(e2s)?;
    out.artifacts.push(path);
    let path = ctx.out.join("min_fluidisation.csv");
    std::fs::write(&path, &csv).map_err(e2s)?;
    out.artifacts.push(path);
    // The fluidisation curve: dp against U, with the bed weight and U_mf.
    let plot = Plot::new(
        "Fluidisation curve (0.85 mm glass, rising and held inflow)",
        "superficial velocity U [m/s]",
        "bed pressure drop [Pa]",
    )
    .with(Series::new("cfddem", samples.clone(), Style::Line))
    .with(Series::new(
        format!("bed weight / area {weight:.0} Pa"),
        vec![(0.0, weight), (u, weight)],
        Style::Dashed,
    ))
    .with(Series::new(
        "held inflow: mean over the hold",
        holds.iter().map(|h| (h.u, h.dp_mean)).collect(),
        Style::Markers,
    ))
    .with(Series::new(
        format!("U_mf = {u_mf:.3} m/s"),
        vec![(u_mf, 0.0), (u_mf, 1.2 * weight)],
        Style::Dashed,
    ))
    .with(Series::new(
        format!("Ergun U_mf = {u_ergun:.3} m/s"),
        vec![(u_ergun, 0.0), (u_ergun, 1.2 * weight)],
        Style::Dashed,
    ));
    let svg = ctx.out.join("min_fluidisation.svg");
    plot.write(&svg).map_err(e2s)?;
    out.artifacts.push(svg);
    // The held inflow against time, with the window's mean and the weight.
    let (t0, t1) = (hold.series.first().map_or(0.0, |s| s.0), hold.series.last().map_or(1.0, |s| s.0));
    let plot = Plot::new(
        format!("Bed pressure drop at a held inflow U = {:.3} m/s", hold.u),
        "time [s]",
        "bed pressure drop [Pa]",
    )
    .with(Series::new("cfddem", hold.series.clone(), Style::Line))
    .with(Series::new(
        format!("bed weight / area {weight:.1} Pa"),
        vec![(t0, weight), (t1, weight)],
        Style::Dashed,
    ))
    .with(Series::new(
        format!("mean over the window {:.1} Pa", hold.dp_mean),
        vec![(t1 - hold.t_win, hold.dp_mean), (t1, hold.dp_mean)],
        Style::Dashed,
    ));
    let svg = ctx.out.join("min_fluidisation_hold.svg");
    plot.write(&svg).map_err(e2s)?;
    out.artifacts.push(svg);
    Ok(out)
}
