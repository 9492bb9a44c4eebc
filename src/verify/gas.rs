//! Gas-phase verification checks (cases in `verification/gas/`).

use super::registry::CheckFn;
use super::{e2s, CheckContext, CheckOutput, Measured};
use crate::gas::{dbed_zehner_schluender, Gas, GasParams, Scheme};
use crate::grid::{Boundaries, Grid, Patch, PatchKind, Side, SideBc, Wall};
use crate::linsolve::SolverParams;
use std::f64::consts::PI;

/// The gas checks, by name.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("gas_poiseuille", poiseuille as CheckFn),
        ("gas_taylor_green", taylor_green as CheckFn),
        ("gas_species_mms", species_mms as CheckFn),
        ("gas_erfc_slab", erfc_slab as CheckFn),
        ("gas_vans_mms", vans_mms as CheckFn),
        ("gas_free_stream", free_stream as CheckFn),
        ("gas_budgets", budgets as CheckFn),
        ("gas_openfoam_empty_riser", openfoam_empty_riser as CheckFn),
    ]
}

/// Solver parameters with relative tolerance `tol` and no absolute floor.
pub(crate) fn tight(tol: f64) -> SolverParams {
    SolverParams {
        rel_tol: tol,
        abs_tol: 1e-300,
        max_iter: 2000,
    }
}

/// Observed order from errors on grids refined by 2.
fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse / e_fine).log2()
}

/// 4th-order central difference of `f` in coordinate `dir` (3 = time).
fn d1(f: &dyn Fn([f64; 4]) -> f64, x: [f64; 4], dir: usize) -> f64 {
    let h = 1e-3;
    let at = |s: f64| {
        let mut y = x;
        y[dir] += s;
        f(y)
    };
    (8.0 * (at(h) - at(-h)) - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h)
}

fn periodic_gas(n: [usize; 3], ext: [f64; 3], params: GasParams, species: Vec<(String, f64, f64)>) -> Gas {
    let g = Grid::new(n, ext, [0.0; 3]);
    let mut sides = [SideBc::Periodic; 6];
    if n[2] == 1 {
        sides[4] = SideBc::Wall(Wall::FreeSlip);
        sides[5] = SideBc::Wall(Wall::FreeSlip);
    }
    let bc = Boundaries::new(&g, sides, vec![]).expect("periodic set-up");
    Gas::new(g, bc, params, species)
}

/// (4) Plane Poiseuille flow in a pseudo-2D channel along z: uniform inflow,
/// outflow at prescribed pressure, no-slip walls at x = 0, H, free-slip in y.
fn poiseuille(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let nx = if ctx.full { 64 } else { 32 };
    let (h_ch, len, u_mean, mu, rho) = (0.01, 0.06, 0.01, 0.01, 1.0);
    let g = Grid::new([nx, 1, 48], [h_ch, h_ch / nx as f64, len], [0.0; 3]);
    let mut sides = [SideBc::Wall(Wall::NoSlip); 6];
    sides[2] = SideBc::Wall(Wall::FreeSlip);
    sides[3] = SideBc::Wall(Wall::FreeSlip);
    let ext = g.extent();
    let patches = vec![
        Patch {
            name: "inlet".into(),
            side: Side::ZLo,
            lo: [0.0, 0.0],
            hi: [ext[0], ext[1]],
            kind: PatchKind::Inflow {
                velocity: u_mean,
                species: vec![],
                superficial: false,
            },
        },
        Patch {
            name: "outlet".into(),
            side: Side::ZHi,
            lo: [0.0, 0.0],
            hi: [ext[0], ext[1]],
            kind: PatchKind::Outflow { pressure: 0.0 },
        },
    ];
    let bc = Boundaries::new(&g, sides, patches).map_err(|e| e.message)?;
    let params = GasParams {
        rho,
        mu,
        dt: 2e-3,
        scheme: Scheme::Barton,
        pressure: tight(1e-12),
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![]);
    let mut last = 0.0;
    for _ in 0..300 {
        let info = gas.step().map_err(e2s)?;
        last = info.pressure.iterations as f64;
    }
    let _ = last;
    // Profile at 5/6 of the length; pressure gradient between 1/2 and 5/6.
    let (k1, k2) = (24isize, 40isize);
    let umax = 1.5 * u_mean;
    let mut err: f64 = 0.0;
    let mut code = Vec::new();
    for i in 0..nx as isize {
        let x = g.cell_centre(i, 0, k2)[0];
        let exact = umax * (1.0 - (2.0 * x / h_ch - 1.0).powi(2));
        code.push((x, gas.u[2][g.idx(i, 0, k2)]));
        err = err.max((gas.u[2][g.idx(i, 0, k2)] - exact).abs() / umax);
    }
    let exact: Vec<(f64, f64)> = (0..=100)
        .map(|q| {
            let x = q as f64 / 100.0 * h_ch;
            (x, umax * (1.0 - (2.0 * x / h_ch - 1.0).powi(2)))
        })
        .collect();
    let plot = crate::output::plot::Plot::new(
        format!(
            "Plane Poiseuille flow: profile at z = {:.3} m ({nx} cells across)",
            g.cell_centre(0, 0, k2)[2]
        ),
        "x [m]",
        "axial velocity [m/s]",
    )
    .with(crate::output::plot::Series::new(
        "cfddem",
        code,
        crate::output::plot::Style::Markers,
    ))
    .with(crate::output::plot::Series::new(
        "parabola",
        exact,
        crate::output::plot::Style::Dashed,
    ));
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    let svg = ctx.out.join("poiseuille_profile.svg");
    plot.write(&svg).map_err(e2s)?;
    let mut dp = 0.0;
    for i in 0..nx as isize {
        dp += gas.p[g.idx(i, 0, k1)] - gas.p[g.idx(i, 0, k2)];
    }
    let grad = dp / nx as f64 / ((k2 - k1) as f64 * g.h[2]);
    let exact_grad = 12.0 * mu * u_mean / (h_ch * h_ch);
    Ok(CheckOutput {
        measured: vec![
            Measured::value("profile_max_rel_error", err),
            Measured::against("pressure_gradient", grad, exact_grad, "12 mu U / H^2 (plane Poiseuille)"),
        ],
        artifacts: vec![svg],
    })
}

/// (5) Taylor–Green vortex in a periodic square, dt ~ h^2.
fn taylor_green(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let nu = 0.1;
    let t_end = 1.0;
    let grids: &[usize] = if ctx.full { &[16, 32, 64, 128] } else { &[16, 32, 64] };
    let mut errs = Vec::new();
    let mut rate = 0.0;
    for &n in grids {
        let h = 2.0 * PI / n as f64;
        let steps = (t_end / (0.5 * h * h)).ceil() as usize;
        let dt = t_end / steps as f64;
        let params = GasParams {
            rho: 1.0,
            mu: nu,
            dt,
            scheme: Scheme::Barton,
            cfl_max: 2.0,
            pressure: tight(1e-12),
            ..Default::default()
        };
        let mut gas = periodic_gas([n, n, 1], [2.0 * PI, 2.0 * PI, h], params, vec![]);
        let g = gas.grid.clone();
        let exact = |d: usize, x: [f64; 3], t: f64| {
            let a = (-2.0 * nu * t).exp();
            if d == 0 {
                x[0].sin() * x[1].cos() * a
            } else {
                -x[0].cos() * x[1].sin() * a
            }
        };
        for d in 0..2 {
            for j in 0..n as isize {
                for i in 0..n as isize {
                    gas.u[d][g.idx(i, j, 0)] = exact(d, g.face_centre(d, i, j, 0), 0.0);
                }
            }
        }
        g.for_each_cell(|i, j, _, c| {
            let x = g.cell_centre(i, j, 0);
            gas.p[c] = 0.25 * ((2.0 * x[0]).cos() + (2.0 * x[1]).cos());
        });
        gas.apply_velocity_bc();
        let ke = |gas: &Gas| -> f64 {
            let mut s = 0.0;
            g.for_each_cell(|_, _, _, c| s += gas.u[0][c].powi(2) + gas.u[1][c].powi(2));
            s
        };
        let ke0 = ke(&gas);
        for _ in 0..steps {
            gas.step().map_err(e2s)?;
        }
        rate = -(ke(&gas) / ke0).ln() / t_end;
        let mut e2 = 0.0;
        for d in 0..2 {
            for j in 0..n as isize {
                for i in 0..n as isize {
                    let v = gas.u[d][g.idx(i, j, 0)] - exact(d, g.face_centre(d, i, j, 0), t_end);
                    e2 += v * v;
                }
            }
        }
        errs.push((e2 / (2 * n * n) as f64).sqrt());
    }
    let m = errs.len();
    Ok(CheckOutput {
        measured: vec![
            Measured::against("ke_decay_rate", rate, 4.0 * nu, "4 nu k^2, k = 1 (exact Taylor-Green)"),
            Measured::value("velocity_l2_order", order(errs[m - 2], errs[m - 1])),
            Measured::value("velocity_l2_error_finest", errs[m - 1]),
        ],
        artifacts: vec![],
    })
}

// --- (1) manufactured convection–diffusion of a species ---------------------

const MMS_D: f64 = 0.05;
const MMS_SINK: f64 = 1.0;

fn mms_eps(x: [f64; 4]) -> f64 {
    0.75 + 0.15 * x[0].sin() * (2.0 * x[1] + x[2]).cos()
}
fn mms_w(x: [f64; 4]) -> f64 {
    0.5 + 0.3 * x[0].sin() * x[1].cos() * x[2].sin()
}
/// Vector potential: `a1(y, z)` on x-edges, `a3(x, y)` on z-edges.
fn mms_a1(y: f64, z: f64) -> f64 {
    0.5 * y.sin() * z.sin()
}
fn mms_a3(x: f64, y: f64) -> f64 {
    x.sin() * y.sin()
}
const MMS_G0: [f64; 3] = [0.5, 0.3, 0.2];
/// The continuous flux `eps u = G0 + curl A`.
fn mms_g(x: [f64; 4]) -> [f64; 3] {
    [
        MMS_G0[0] + x[0].sin() * x[1].cos(),
        MMS_G0[1] + 0.5 * x[1].sin() * x[2].cos() - x[0].cos() * x[1].sin(),
        MMS_G0[2] - 0.5 * x[1].cos() * x[2].sin(),
    ]
}

/// Source of the steady species equation with rho = 1.
fn mms_source(x: [f64; 4]) -> f64 {
    let gvec = mms_g(x);
    let mut conv = 0.0;
    let mut diff = 0.0;
    for (e, ge) in gvec.iter().enumerate() {
        conv += ge * d1(&mms_w, x, e);
        let flux = move |y: [f64; 4]| dbed_zehner_schluender(MMS_D, mms_eps(y)) * d1(&mms_w, y, e);
        diff += d1(&flux, x, e);
    }
    conv - diff + MMS_SINK * mms_w(x)
}

/// Mean absolute error of the steady species MMS on `n^3` cells with `scheme`
/// (also the scheme work–precision chart of `verification/stability/`).
pub(crate) fn species_mms_error(n: usize, scheme: Scheme) -> Result<f64, String> {
    let l = 2.0 * PI;
    let params = GasParams {
        rho: 1.0,
        dt: 20.0,
        scheme,
        species: tight(1e-12),
        ..Default::default()
    };
    let mut gas = periodic_gas([n; 3], [l; 3], params, vec![("a".into(), MMS_D, 0.5)]);
    let g = gas.grid.clone();
    let h = g.h;
    g.for_each_cell(|i, j, k, c| {
        let p = g.cell_centre(i, j, k);
        let x = [p[0], p[1], p[2], 0.0];
        gas.eps[c] = mms_eps(x);
        gas.species[0].sink_coef[c] = MMS_SINK;
        gas.species[0].sink_rate[c] = -mms_source(x);
    });
    gas.eps_next.copy_from_slice(&gas.eps);
    g.fill_ghosts_mirror(&mut gas.eps, [true; 3]);
    // Discretely divergence-free fluxes from the vector potential on edges.
    for k in 0..n as isize {
        for j in 0..n as isize {
            for i in 0..n as isize {
                let (xi, yj, zk) = (i as f64 * h[0], j as f64 * h[1], k as f64 * h[2]);
                let gx = MMS_G0[0] + (mms_a3(xi, yj + h[1]) - mms_a3(xi, yj)) / h[1];
                let gy = MMS_G0[1] + (mms_a1(yj, zk + h[2]) - mms_a1(yj, zk)) / h[2] - (mms_a3(xi + h[0], yj) - mms_a3(xi, yj)) / h[0];
                let gz = MMS_G0[2] - (mms_a1(yj + h[1], zk) - mms_a1(yj, zk)) / h[1];
                for (d, gv) in [gx, gy, gz].into_iter().enumerate() {
                    let f = g.idx(i, j, k);
                    let ef = 0.5 * (gas.eps[f - g.stride(d)] + gas.eps[f]);
                    gas.u[d][f] = gv / ef;
                }
            }
        }
    }
    let mut prev = gas.species[0].w.clone();
    for it in 0..400 {
        gas.step_species().map_err(e2s)?;
        let mut change: f64 = 0.0;
        g.for_each_cell(|_, _, _, c| change = change.max((gas.species[0].w[c] - prev[c]).abs()));
        prev.copy_from_slice(&gas.species[0].w);
        if change < 1e-11 {
            break;
        }
        if it == 399 {
            return Err(format!("species MMS n={n} {scheme:?}: no steady state (change {change:e})"));
        }
    }
    let mut e1 = 0.0;
    g.for_each_cell(|i, j, k, c| {
        let p = g.cell_centre(i, j, k);
        e1 += (gas.species[0].w[c] - mms_w([p[0], p[1], p[2], 0.0])).abs();
    });
    Ok(e1 / g.n_cells() as f64)
}

fn species_mms(ctx: &CheckContext) -> Result<CheckOutput, String> {
    use crate::output::plot::{Plot, Series, Style};
    let grids: &[usize] = if ctx.full { &[20, 40, 80] } else { &[8, 16, 32] };
    let mut measured = Vec::new();
    let mut plot = Plot::new(
        "Species MMS: L1 error against cell size",
        "cell size h [m] (domain 2 pi m)",
        "L1 error of w",
    )
    .log_log();
    let hs: Vec<f64> = grids.iter().map(|&n| 2.0 * PI / n as f64).collect();
    for (scheme, name) in [
        (Scheme::Upwind, "upwind"),
        (Scheme::Barton, "barton"),
        (Scheme::VanLeer, "van_leer"),
    ] {
        let errs: Vec<f64> = grids.iter().map(|&n| species_mms_error(n, scheme)).collect::<Result<_, _>>()?;
        measured.push(Measured::value(format!("{name}_order"), order(errs[1], errs[2])));
        measured.push(Measured::value(format!("{name}_l1_error_finest"), errs[2]));
        plot = plot.with(Series::new(
            name,
            hs.iter().copied().zip(errs.iter().copied()).collect(),
            Style::LineMarkers,
        ));
        if name == "barton" {
            // Guide lines through the coarsest Barton error.
            for (p, label) in [(1, "slope 1"), (2, "slope 2")] {
                let pts = hs.iter().map(|&h| (h, errs[0] * (h / hs[0]).powi(p))).collect();
                plot = plot.with(Series::new(label, pts, Style::Dashed));
            }
        }
    }
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    let svg = ctx.out.join("species_mms_error.svg");
    plot.write(&svg).map_err(e2s)?;
    Ok(CheckOutput {
        measured,
        artifacts: vec![svg],
    })
}

/// (3) 1D diffusion into a slab of uniform voidage from a fixed-composition face.
fn erfc_slab(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let (nz, len, d_ab, eps0, t_end, dt) = (200, 0.01, 1e-5, 0.6, 0.3, 2e-4);
    let g = Grid::new([1, 1, nz], [len / nz as f64, len / nz as f64, len], [0.0; 3]);
    let ext = g.extent();
    let patches = vec![Patch {
        name: "face".into(),
        side: Side::ZLo,
        lo: [0.0, 0.0],
        hi: [ext[0], ext[1]],
        kind: PatchKind::Inflow {
            velocity: 0.0,
            species: vec![1.0],
            superficial: false,
        },
    }];
    let bc = Boundaries::new(&g, [SideBc::Wall(Wall::FreeSlip); 6], patches).map_err(|e| e.message)?;
    let params = GasParams {
        rho: 1.2,
        dt,
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![("a".into(), d_ab, 0.0)]);
    gas.eps.iter_mut().for_each(|v| *v = eps0);
    gas.eps_next.iter_mut().for_each(|v| *v = eps0);
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        gas.step_species().map_err(e2s)?;
    }
    let d_eff = dbed_zehner_schluender(d_ab, eps0) / eps0;
    let mut err: f64 = 0.0;
    let mut uptake = 0.0;
    for k in 0..nz as isize {
        let c = g.idx(0, 0, k);
        let z = g.cell_centre(0, 0, k)[2];
        let exact = erfc(z / (2.0 * (d_eff * t_end).sqrt()));
        err = err.max((gas.species[0].w[c] - exact).abs());
        uptake += eps0 * gas.species[0].w[c] * g.h[2];
    }
    let exact_uptake = eps0 * 2.0 * (d_eff * t_end / PI).sqrt();
    Ok(CheckOutput {
        measured: vec![
            Measured::value("max_abs_error", err),
            Measured::against(
                "uptake_per_area",
                uptake,
                exact_uptake,
                "2 eps sqrt(D_eff t / pi), D_eff = Dbed/eps",
            ),
        ],
        artifacts: vec![],
    })
}

/// Complementary error function (W. J. Cody's rational approximations are
/// not needed here: erfc via a continued-fraction-free series/asymptotic
/// switch accurate to ~1e-13 for the arguments used).
fn erfc(x: f64) -> f64 {
    if x < 3.0 {
        // erf by its Taylor series.
        let mut term = x;
        let mut sum = x;
        let x2 = x * x;
        for n in 1..200 {
            term *= -x2 / n as f64;
            let add = term / (2 * n + 1) as f64;
            sum += add;
            if add.abs() < 1e-17 {
                break;
            }
        }
        1.0 - 2.0 / PI.sqrt() * sum
    } else {
        // Asymptotic expansion.
        let x2 = x * x;
        let mut s = 1.0;
        let mut t = 1.0;
        for n in 1..8 {
            t *= -((2 * n - 1) as f64) / (2.0 * x2);
            s += t;
        }
        (-x2).exp() / (x * PI.sqrt()) * s
    }
}

// --- (2) VANS MMS --------------------------------------------------------

const VM_C: f64 = 1.0;
const VM_MU: f64 = 0.05;

fn vm_eps(x: [f64; 4]) -> f64 {
    0.7 + 0.15 * (x[0] - VM_C * x[3]).sin() * x[1].cos()
}
/// Flux `eps u = c eps e_x + curl(a3 e_z)`, `a3 = 0.3 sin x sin y cos t`:
/// `d(eps)/dt + div(eps u) = 0` exactly.
fn vm_u(x: [f64; 4], d: usize) -> f64 {
    let ct = 0.3 * x[3].cos();
    let g = match d {
        0 => VM_C * vm_eps(x) + ct * x[0].sin() * x[1].cos(),
        1 => -ct * x[0].cos() * x[1].sin(),
        _ => 0.0,
    };
    g / vm_eps(x)
}
fn vm_p(x: [f64; 4]) -> f64 {
    0.2 * x[0].cos() * x[1].sin() * (1.0 + x[3])
}
/// Velocity gradient `du_i/dx_j` by 4th-order differences.
fn vm_grad(x: [f64; 4], i: usize, j: usize) -> f64 {
    d1(&|z| vm_u(z, i), x, j)
}

/// Momentum source with rho = 1.
fn vm_source(x: [f64; 4], i: usize) -> f64 {
    let ui = move |y: [f64; 4]| vm_eps(y) * vm_u(y, i);
    let mut s = d1(&ui, x, 3) + vm_eps(x) * d1(&vm_p, x, i);
    for j in 0..2 {
        let conv = move |y: [f64; 4]| vm_eps(y) * vm_u(y, i) * vm_u(y, j);
        s += d1(&conv, x, j);
        let stress = move |y: [f64; 4]| {
            let mut t = vm_grad(y, i, j) + vm_grad(y, j, i);
            if i == j {
                t -= 2.0 / 3.0 * (vm_grad(y, 0, 0) + vm_grad(y, 1, 1));
            }
            vm_eps(y) * VM_MU * t
        };
        s -= d1(&stress, x, j);
    }
    s
}

/// Run the VANS MMS to `t_end` with `scheme`; returns the final state and the
/// face-velocity errors (also the scheme work–precision chart of
/// `verification/stability/`).
pub(crate) fn vans_run(n: usize, dt: f64, t_end: f64, scheme: Scheme) -> Result<(Gas, Vec<f64>), String> {
    let l = 2.0 * PI;
    let params = GasParams {
        rho: 1.0,
        mu: VM_MU,
        dt,
        scheme,
        cfl_max: 5.0,
        pressure: tight(1e-12),
        ..Default::default()
    };
    let mut gas = periodic_gas([n, n, 1], [l, l, l / n as f64], params, vec![]);
    let g = gas.grid.clone();
    let set_eps = |f: &mut Vec<f64>, t: f64| {
        g.for_each_cell(|i, j, _, c| {
            let p = g.cell_centre(i, j, 0);
            f[c] = vm_eps([p[0], p[1], 0.0, t]);
        })
    };
    set_eps(&mut gas.eps, 0.0);
    for d in 0..2 {
        for j in 0..n as isize {
            for i in 0..n as isize {
                let p = g.face_centre(d, i, j, 0);
                gas.u[d][g.idx(i, j, 0)] = vm_u([p[0], p[1], 0.0, 0.0], d);
            }
        }
    }
    g.for_each_cell(|i, j, _, c| {
        let p = g.cell_centre(i, j, 0);
        gas.p[c] = vm_p([p[0], p[1], 0.0, 0.0]);
    });
    let steps = (t_end / dt).round() as usize;
    for s in 0..steps {
        let t1 = (s + 1) as f64 * dt;
        set_eps(&mut gas.eps_next, t1);
        for d in 0..2 {
            for j in 0..n as isize {
                for i in 0..n as isize {
                    let p = g.face_centre(d, i, j, 0);
                    gas.force[d][g.idx(i, j, 0)] = vm_source([p[0], p[1], 0.0, t1], d);
                }
            }
        }
        gas.step().map_err(e2s)?;
    }
    let mut err = Vec::new();
    for d in 0..2 {
        for j in 0..n as isize {
            for i in 0..n as isize {
                let p = g.face_centre(d, i, j, 0);
                err.push(gas.u[d][g.idx(i, j, 0)] - vm_u([p[0], p[1], 0.0, t_end], d));
            }
        }
    }
    Ok((gas, err))
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

fn vans_mms(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let t_end = 0.1;
    // Space: dt small against the spatial error.
    let grids: &[usize] = if ctx.full { &[16, 32, 64] } else { &[8, 16, 32] };
    let mut es = Vec::new();
    for &n in grids {
        let (_, e) = vans_run(n, 5e-4, t_end, Scheme::Barton)?;
        es.push(rms(&e));
    }
    let m = es.len();
    // Time: self-convergence on one grid.
    let n = if ctx.full { 32 } else { 16 };
    let mut sol = Vec::new();
    for dt in [0.01, 0.005, 0.0025] {
        let (gas, _) = vans_run(n, dt, t_end, Scheme::Barton)?;
        sol.push(gas.u.clone());
    }
    let diff = |a: &[Vec<f64>; 3], b: &[Vec<f64>; 3]| -> f64 {
        let mut s = 0.0;
        for d in 0..2 {
            for (x, y) in a[d].iter().zip(&b[d]) {
                s += (x - y).powi(2);
            }
        }
        s.sqrt()
    };
    let time_order = order(diff(&sol[0], &sol[1]), diff(&sol[1], &sol[2]));
    Ok(CheckOutput {
        measured: vec![
            Measured::value("space_order", order(es[m - 2], es[m - 1])),
            Measured::value("space_rms_error_finest", es[m - 1]),
            Measured::value("time_order", time_order),
        ],
        artifacts: vec![],
    })
}

// --- (6) free stream and (7) budgets -------------------------------------

fn column(n: [usize; 3], ext: [f64; 3], side_outlet: bool, species: Vec<f64>, u_in: f64) -> Result<(Grid, Boundaries), String> {
    let g = Grid::new(n, ext, [0.0; 3]);
    let mut patches = vec![Patch {
        name: "inlet".into(),
        side: Side::ZLo,
        lo: [0.0, 0.0],
        hi: [ext[0], ext[1]],
        kind: PatchKind::Inflow {
            velocity: u_in,
            species,
            superficial: false,
        },
    }];
    if side_outlet {
        let top = 0.25 * ext[2];
        patches.push(Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, ext[2] - top],
            hi: [ext[1], ext[2]],
            kind: PatchKind::Outflow { pressure: 0.0 },
        });
    } else {
        patches.push(Patch {
            name: "outlet".into(),
            side: Side::ZHi,
            lo: [0.0, 0.0],
            hi: [ext[0], ext[1]],
            kind: PatchKind::Outflow { pressure: 0.0 },
        });
    }
    let bc = Boundaries::new(&g, [SideBc::Wall(Wall::FreeSlip); 6], patches).map_err(|e| e.message)?;
    Ok((g, bc))
}

fn free_stream(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let w0 = 0.3;
    // 3D voidage: a uniform composition stays uniform.
    let (g, bc) = column([6, 6, 24], [0.06, 0.06, 0.24], false, vec![w0], 0.5)?;
    let params = GasParams {
        mu: 1.8e-5,
        dt: 2e-3,
        pressure: tight(1e-13),
        species: tight(1e-14),
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params.clone(), vec![("a".into(), 1e-5, w0)]);
    g.for_each_cell(|i, j, k, c| {
        let x = g.cell_centre(i, j, k);
        gas.eps[c] = 0.6 + 0.3 * (20.0 * x[0]).sin().powi(2) * (10.0 * x[2] + 30.0 * x[1]).cos().abs();
    });
    gas.eps_next.copy_from_slice(&gas.eps);
    for _ in 0..50 {
        gas.step().map_err(e2s)?;
    }
    let mut dev: f64 = 0.0;
    g.for_each_cell(|_, _, _, c| dev = dev.max((gas.species[0].w[c] - w0).abs()));
    // Axial voidage only: the superficial velocity stays uniform.
    let (g, bc) = column([4, 4, 24], [0.04, 0.04, 0.24], false, vec![w0], 0.5)?;
    let mut gas = Gas::new(g.clone(), bc, params, vec![("a".into(), 1e-5, w0)]);
    g.for_each_cell(|_, _, k, c| gas.eps[c] = 0.5 + 0.4 * (0.5 * k as f64).sin().powi(2));
    gas.eps_next.copy_from_slice(&gas.eps);
    for _ in 0..50 {
        gas.step().map_err(e2s)?;
    }
    let mut sdev: f64 = 0.0;
    let mut lateral: f64 = 0.0;
    let e = &gas.eps;
    // The superficial inflow: eps of the first cell times the interstitial inflow velocity.
    let u_s = e[g.idx(0, 0, 0)] * 0.5;
    g.for_each_cell(|_, _, k, c| {
        if k > 0 {
            let ef = 0.5 * (e[c - g.stride(2)] + e[c]);
            sdev = sdev.max((ef * gas.u[2][c] - u_s).abs() / u_s);
        }
        lateral = lateral.max(gas.u[0][c].abs()).max(gas.u[1][c].abs());
    });
    Ok(CheckOutput {
        measured: vec![
            Measured::value("uniform_w_max_deviation", dev),
            Measured::value("superficial_velocity_rel_deviation", sdev),
            Measured::value("lateral_velocity_max", lateral),
        ],
        artifacts: vec![],
    })
}

fn budgets(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let (mut gmax, mut smax, mut mmax, mut bmin): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, f64::INFINITY);
    // Free-slip walls (the mass budgets' scene), then no-slip ones (wall
    // shear in the momentum budget).
    for wall in [Wall::FreeSlip, Wall::NoSlip] {
        let (g, bc) = column([8, 3, 40], [0.02, 0.0075, 0.1], true, vec![0.01, 1.0], 1.0)?;
        let bc = Boundaries::new(&g, [SideBc::Wall(wall); 6], bc.patches.clone()).map_err(|e| e.message)?;
        let params = GasParams {
            dt: 5e-5,
            gravity: [0.0, 0.0, -9.81],
            budgets: true,
            pressure: tight(1e-14),
            species: tight(1e-15),
            momentum: tight(1e-12),
            ..Default::default()
        };
        let mut gas = Gas::new(
            g.clone(),
            bc,
            params,
            vec![("reactant".into(), 2e-5, 0.0), ("tracer".into(), 2e-5, 1.0)],
        );
        let field = |x: [f64; 3], t: f64| 0.7 + 0.2 * (100.0 * x[2] - 200.0 * t).sin() * (300.0 * x[0]).cos();
        g.for_each_cell(|i, j, k, c| {
            gas.eps[c] = field(g.cell_centre(i, j, k), 0.0);
            gas.species[0].sink_coef[c] = 50.0;
            gas.drag_coef[2][c] = 1e3;
            gas.force[2][c] = 1e3 * 0.1;
        });
        for s in 0..20 {
            let t1 = (s + 1) as f64 * 5e-5;
            g.for_each_cell(|i, j, k, c| gas.eps_next[c] = field(g.cell_centre(i, j, k), t1));
            let info = gas.step().map_err(e2s)?;
            let b = info.budget.ok_or("no budget")?;
            gmax = gmax.max(b.relative);
            let m = &b.momentum;
            mmax = mmax.max(m.relative);
            // The boundary term against the budget's scale: far above
            // round-off, so that the budget would not close without it.
            let scale = m.pressure_walls[2].abs().max(m.gravity[2].abs()).max(m.after[2].abs());
            bmin = bmin.min((m.boundary[0].abs() + m.boundary[2].abs()) / scale);
            for sb in &b.species {
                smax = smax.max(sb.relative);
            }
        }
    }
    Ok(CheckOutput {
        measured: vec![
            Measured::value("gas_mass_rel_residual_max", gmax),
            Measured::value("species_mass_rel_residual_max", smax),
            Measured::value("gas_momentum_rel_residual_max", mmax),
            Measured::value("momentum_boundary_share_min", bmin),
        ],
        artifacts: vec![],
    })
}

/// One row of `reference/openfoam/empty_riser/profiles.csv`.
#[derive(Debug, serde::Deserialize)]
struct FoamProfileRow {
    x_m: f64,
    uz_m_s: f64,
    target_height_m: f64,
    y_m: f64,
}

/// The empty riser against OpenFOAM's icoFoam on the identical grid
/// (`reference/openfoam/empty_riser`): u_z across the width at mid-depth at
/// z = 0.5 and 1.0 m, and p(z = 0.1) - p(z = 1.4), at t = 0.1 s.
fn openfoam_empty_riser(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let refdir = ctx.dir.join("../../../reference/openfoam/empty_riser");
    let missing =
        |f: &str, e: &dyn std::fmt::Display| format!("{}: {e} (rerun reference/openfoam/run.sh empty_riser)", refdir.join(f).display());
    let mut rows: Vec<FoamProfileRow> = Vec::new();
    let mut rdr = csv::Reader::from_path(refdir.join("profiles.csv")).map_err(|e| missing("profiles.csv", &e))?;
    for r in rdr.deserialize() {
        rows.push(r.map_err(|e| missing("profiles.csv", &e))?);
    }
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(refdir.join("stats.json")).map_err(|e| missing("stats.json", &e))?)
            .map_err(|e| missing("stats.json", &e))?;
    let dp_ref = stats["p_z0.1_minus_z1.4_Pa"]
        .as_f64()
        .ok_or("stats.json: no p_z0.1_minus_z1.4_Pa")?;
    let case = crate::case::Case::from_file(&ctx.dir.join("case.toml")).map_err(e2s)?;
    let section = case.gas.as_ref().ok_or("case.toml has no [gas]")?;
    let mut gas = Gas::from_section(section).map_err(e2s)?;
    let n_steps = (case.simulation.duration / section.dt).round() as usize;
    let t0 = std::time::Instant::now();
    for _ in 0..n_steps {
        gas.step().map_err(e2s)?;
    }
    let wall = t0.elapsed().as_secs_f64();
    let g = gas.grid.clone();
    let sz = g.stride(2);
    // Cell-centre u_z (mean of the two z-faces) and the row-pair mean at a
    // face height, as the reference extraction does.
    let uz_cell = |i: isize, j: isize, k: isize| {
        let c = g.idx(i, j, k);
        0.5 * (gas.u[2][c] + gas.u[2][c + sz])
    };
    use crate::output::plot::{Plot, Series, Style};
    let mut measured = Vec::new();
    let mut csv_out = String::from("target_height_m,x_m,uz_openfoam_m_s,uz_cfddem_m_s\n");
    let mut plot = Plot::new("Empty riser at t = 0.1 s: u_z across the width at mid-depth", "x [m]", "u_z [m/s]");
    for (name, target) in [("uz_profile_z0.5_max_rel_diff", 0.5), ("uz_profile_z1.0_max_rel_diff", 1.0)] {
        let sel: Vec<&FoamProfileRow> = rows
            .iter()
            .filter(|r| (r.target_height_m - target).abs() < 1e-9 && (r.y_m - 0.003).abs() < 1e-6)
            .collect();
        if sel.is_empty() {
            return Err(format!("profiles.csv has no rows at z = {target} m, y = 0.003 m"));
        }
        let j = ((0.003 / g.h[1]) - 0.5).round() as isize;
        let k_face = (target / g.h[2]).round() as isize;
        let mut peak: f64 = 0.0;
        let mut worst: f64 = 0.0;
        let (mut pts_of, mut pts_cf) = (Vec::new(), Vec::new());
        for i in 0..g.n[0] as isize {
            let x = (i as f64 + 0.5) * g.h[0];
            let of: Vec<f64> = sel.iter().filter(|r| (r.x_m - x).abs() < 1e-6).map(|r| r.uz_m_s).collect();
            if of.len() != 2 {
                return Err(format!(
                    "profiles.csv: expected two rows at x = {x} m, z = {target} m, found {}",
                    of.len()
                ));
            }
            let u_of = 0.5 * (of[0] + of[1]);
            let u_cf = 0.5 * (uz_cell(i, j, k_face - 1) + uz_cell(i, j, k_face));
            peak = peak.max(u_of.abs());
            worst = worst.max((u_cf - u_of).abs());
            csv_out += &format!("{target},{x},{u_of},{u_cf}\n");
            pts_of.push((x, u_of));
            pts_cf.push((x, u_cf));
        }
        measured.push(Measured::value(name, worst / peak));
        plot = plot
            .with(Series::new(format!("OpenFOAM, z = {target} m"), pts_of, Style::Dashed))
            .with(Series::new(format!("cfddem, z = {target} m"), pts_cf, Style::Markers));
    }
    // Cross-section mean pressure at a face height: the two rows either side.
    let section_p = |z: f64| {
        let kf = (z / g.h[2]).round() as isize;
        let mut s = 0.0;
        for k in [kf - 1, kf] {
            for j in 0..g.n[1] as isize {
                for i in 0..g.n[0] as isize {
                    s += gas.p[g.idx(i, j, k)];
                }
            }
        }
        s / (2 * g.n[0] * g.n[1]) as f64
    };
    let dp = section_p(0.1) - section_p(1.4);
    measured.push(Measured {
        quantity: "pressure_drop_z0.1_z1.4".into(),
        value: dp,
        expected: Some(dp_ref),
        source: Some("OpenFOAM v1912 icoFoam, reference/openfoam/empty_riser/stats.json".into()),
    });
    eprintln!("openfoam_empty_riser: {n_steps} gas steps, {:.3} s per step", wall / n_steps as f64);
    std::fs::create_dir_all(ctx.out).map_err(e2s)?;
    let path = ctx.out.join("openfoam_empty_riser_profiles.csv");
    crate::output::write_atomic(&path, csv_out.as_bytes()).map_err(e2s)?;
    let svg = ctx.out.join("openfoam_empty_riser_profiles.svg");
    plot.write(&svg).map_err(e2s)?;
    Ok(CheckOutput {
        measured,
        artifacts: vec![path, svg],
    })
}
