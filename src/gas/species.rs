//! Species transport (G3–G4) per cell, with the mass fluxes `rho eps_f u` of
//! the corrected velocities at the new time level:
//! ```text
//! rho (eps^{n+1} w - eps^n w^n) / dt + div(F w)_upwind - div(rho Dbed(eps_f) grad w)
//!     + s_imp w = - s_exp - div(F (w_HO - w_UW))^n
//! ```
//! Inflow faces impose the patch value (convective and diffusive flux),
//! outflow faces have zero normal gradient (convective flux with the cell
//! value), walls no flux. With upwind in the matrix and a discretely
//! divergence-consistent flux the matrix is an M-matrix with row sums
//! `rho eps^n / dt + s_imp >= 0`, so the upwind part keeps `0 <= w <= 1`; the
//! explicit higher-order correction can overshoot by round-off or steep
//! fronts, and the result is clipped to [0, 1] with the clipped mass
//! recorded for the budget.

use super::convection::{face_value, with_face_value};
use super::{dbed_zehner_schluender, inside, plain_range, sub, Gas};
use crate::grid::{others, FaceBc, Grid, PatchKind};
use crate::linsolve::{self, SolverError, SolverInfo};

/// Boundary-flux totals of the last step for one species, kg.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpeciesFluxes {
    pub inflow: f64,
    pub outflow: f64,
    pub consumed: f64,
    pub clipped: f64,
}

/// Whether species `s` is zero in every cell, has no explicit source and
/// enters with zero mass fraction on every inflow patch.
fn is_dormant(gas: &Gas, s: usize) -> bool {
    let sp = &gas.species[s];
    let inflow_zero = gas.bc.patches.iter().all(|p| match &p.kind {
        PatchKind::Inflow { species, .. } => species.get(s).copied().unwrap_or(0.0) == 0.0,
        PatchKind::Outflow { .. } => true,
    });
    inflow_zero && sp.w.iter().all(|&v| v == 0.0) && sp.sink_rate.iter().all(|&v| v == 0.0)
}

/// Solve species `s` over the step; `gas.flux` holds `eps_f^{n+1} u^{n+1}`.
pub(super) fn solve(gas: &mut Gas, g: &Grid, s: usize) -> Result<SolverInfo, SolverError> {
    // A species that is zero everywhere, with no source and zero inflow
    // values, stays exactly zero (the system has a zero right-hand side):
    // skip the solve (a tracer before its pulse).
    if is_dormant(gas, s) {
        gas.species[s].last_fluxes = SpeciesFluxes::default();
        return Ok(SolverInfo::default());
    }
    let rho = gas.params.rho;
    let dt = gas.params.dt;
    let periodic = gas.bc.periodic;
    let scheme = gas.params.scheme;
    let sp = &mut gas.species[s];
    let (eo, en) = (&gas.eps, &gas.eps_next);
    g.fill_ghosts_mirror(&mut sp.w, periodic);
    let w = &sp.w;
    let op = &mut gas.op;
    let rhs = &mut gas.rhs;
    let corr = &mut gas.corr;
    op.unknowns = g.cell_box();
    op.periodic = periodic;
    // The loops run by z-planes in parallel on large grids (each entry the
    // same expression: the same bits for any thread count).
    let par = linsolve::PAR_MIN;
    // No clearing of the neighbour coefficients: the loops over e below set
    // lo[e] and hi[e] at every unknown (zero at a non-periodic side), and
    // the solver reads no other.
    let (sink_coef, sink_rate) = (&sp.sink_coef, &sp.sink_rate);
    // Row by row ([`Grid::par_rows`]): each entry the expression of the
    // cell-by-cell form, in the same order (the same bits).
    g.par_rows(
        &g.cell_box(),
        par,
        [&mut op.diag[..], &mut rhs[..]],
        |c0, [dg, rh], _: &mut [f64; 0]| {
            let n = dg.len();
            let (enr, eor, wr) = (sub(n, en, c0), sub(n, eo, c0), sub(n, w, c0));
            let (sc, sr) = (sub(n, sink_coef, c0), sub(n, sink_rate, c0));
            for q in 0..n {
                dg[q] = rho * enr[q] / dt + sc[q];
                rh[q] = rho * eor[q] * wr[q] / dt - sr[q];
            }
        },
    );
    let d_ab = sp.d_ab;
    for e in 0..3 {
        let se = g.stride(e);
        let he = g.h[e];
        let ne = g.n[e] as isize;
        let flux = &gas.flux[e][..];
        // Deferred-correction fluxes on interior (and periodic) faces.
        let mut fb = g.cell_box();
        fb.hi[e] += 1;
        // The face between cells f - se and f (index ie along e).
        let one = |f: usize, ie: isize| -> f64 {
            let interior = periodic[e] || (ie > 0 && ie < ne);
            let fl = rho * flux[f];
            if !interior || fl == 0.0 {
                return 0.0;
            }
            let (up, c, dn, iu) = if fl > 0.0 {
                (f - 2 * se, f - se, f, ie - 2)
            } else {
                (f + se, f, f - se, ie + 1)
            };
            if inside(g, periodic, e, iu, false) {
                fl * (face_value(scheme, w[up], w[c], w[dn]) - w[c])
            } else {
                0.0
            }
        };
        g.par_rows(&fb, par, [&mut corr[..]], |c0, [cr], _: &mut [f64; 0]| {
            let n = cr.len();
            let [i0, j, k] = g.ijk(c0);
            // Faces 2 ..= ne - 2 (all on a periodic axis) have both
            // upwind stencils inside: one loop without boundary tests.
            let (qa, qb) = plain_range(n, e, [i0, j, k], periodic[e], 2, ne - 2);
            for q in (0..qa).chain(qb..n) {
                cr[q] = one(c0 + q, [i0 + q as isize, j, k][e]);
            }
            let (a, m) = (c0 + qa, qb - qa);
            let rows = [
                sub(m, flux, a),
                sub(m, w, a - 2 * se),
                sub(m, w, a - se),
                sub(m, w, a),
                sub(m, w, a + se),
            ];
            let cr = &mut cr[qa..qb];
            with_face_value!(scheme, |face| corr_run(rho, rows, cr, face));
        });
        let corr = &corr[..];
        g.par_rows(
            &g.cell_box(),
            par,
            [&mut op.hi[e][..], &mut op.lo[e][..], &mut op.diag[..], &mut rhs[..]],
            |c0, out, _: &mut [f64; 0]| {
                let n = out[0].len();
                let [i0, j, k] = g.ijk(c0);
                let r = CellRows {
                    fh: sub(n, flux, c0 + se),
                    fl: sub(n, flux, c0),
                    ch: sub(n, corr, c0 + se),
                    cl: sub(n, corr, c0),
                    e0: sub(n, en, c0),
                    eh: sub(n, en, c0 + se),
                    el: sub(n, en, c0 - se),
                };
                let kc = (rho, he, d_ab);
                // Whether the cell at ie has a high / low neighbour along e.
                let ends = |ie: isize| (periodic[e] || ie + 1 < ne, periodic[e] || ie > 0);
                let mut run = |q0: usize, q1: usize, nb: (bool, bool)| {
                    let o = &mut *out;
                    match nb {
                        (true, true) => cell_rows::<true, true>(&r, kc, q0, q1, o),
                        (true, false) => cell_rows::<true, false>(&r, kc, q0, q1, o),
                        (false, true) => cell_rows::<false, true>(&r, kc, q0, q1, o),
                        (false, false) => cell_rows::<false, false>(&r, kc, q0, q1, o),
                    }
                };
                if e == 0 {
                    let (qa, qb) = plain_range(n, e, [i0, j, k], periodic[e], 1, ne - 2);
                    for q in (0..qa).chain(qb..n) {
                        run(q, q + 1, ends(i0 + q as isize));
                    }
                    run(qa, qb, (true, true));
                } else {
                    run(0, n, ends([i0, j, k][e]));
                }
            },
        );
    }
    // Boundary faces.
    let bc = &gas.bc;
    let flux = &gas.flux;
    bc.for_each_boundary_face(g, |side, face, c, fbc| {
        let d = side.dir();
        let h = g.h[d];
        // Mass flux into the domain, kg m^-2 s^-1.
        let f_in = -side.outward() * rho * flux[d][face];
        match fbc {
            FaceBc::Inflow(pi) => {
                if let PatchKind::Inflow { species, .. } = &bc.patches[pi].kind {
                    let w_in = species.get(s).copied().unwrap_or(0.0);
                    let dd = 2.0 * rho * dbed_zehner_schluender(d_ab, en[c]) / (h * h);
                    if f_in > 0.0 {
                        rhs[c] += f_in / h * w_in;
                    } else {
                        op.diag[c] += -f_in / h;
                    }
                    op.diag[c] += dd;
                    rhs[c] += dd * w_in;
                }
            }
            FaceBc::Outflow(_) => op.diag[c] += -f_in / h,
            FaceBc::Wall(_) | FaceBc::Periodic => {}
        }
    });
    let info = linsolve::bicgstab(g, op, rhs, &mut sp.w, &gas.params.species, &mut gas.work)?;
    // The fluxes of the step for the budget (unclipped values), then clip.
    let mut fl = SpeciesFluxes::default();
    let vol = g.cell_volume();
    let w = &mut sp.w;
    bc.for_each_boundary_face(g, |side, face, c, fbc| {
        let d = side.dir();
        let (a, b) = others(d);
        let area = g.h[a] * g.h[b];
        let f_in = -side.outward() * rho * flux[d][face];
        match fbc {
            FaceBc::Inflow(pi) => {
                if let PatchKind::Inflow { species, .. } = &bc.patches[pi].kind {
                    let w_in = species.get(s).copied().unwrap_or(0.0);
                    let dd = 2.0 * rho * dbed_zehner_schluender(d_ab, en[c]) / g.h[d];
                    let conv = if f_in > 0.0 { f_in * w_in } else { f_in * w[c] };
                    fl.inflow += (conv + dd * (w_in - w[c])) * area * dt;
                }
            }
            FaceBc::Outflow(_) => fl.outflow += -f_in * w[c] * area * dt,
            FaceBc::Wall(_) | FaceBc::Periodic => {}
        }
    });
    // Clip, and the fluxes of the step for the budget.
    let mut clipped = 0.0;
    let mut consumed = 0.0;
    g.for_each_cell(|_, _, _, c| {
        let v = w[c].clamp(0.0, 1.0);
        clipped += rho * en[c] * (v - w[c]) * vol;
        consumed += (sp.sink_coef[c] * w[c] + sp.sink_rate[c]) * vol * dt;
        w[c] = v;
    });
    fl.consumed = consumed;
    fl.clipped = clipped;
    sp.last_fluxes = fl;
    Ok(info)
}

/// [`solve`]'s deferred correction over a run of faces whose upwind
/// stencils are inside for either flux sign (`face`: the scheme's face
/// value, from [`with_face_value`]). `rows`: the face's velocity flux
/// `eps_f u` and the mass fraction in the cells `f - 2 se`, `f - se`, `f`,
/// `f + se`. Both candidate stencils are read and one selected: no
/// branches, vector code, the values of the face-by-face form.
#[inline(always)]
fn corr_run(rho: f64, [flux, w2, w1, w0, wp]: [&[f64]; 5], cr: &mut [f64], face: impl Fn(f64, f64, f64) -> f64) {
    let m = cr.len();
    let (flux, w2, w1, w0, wp) = (&flux[..m], &w2[..m], &w1[..m], &w0[..m], &wp[..m]);
    for q in 0..m {
        let fl = rho * flux[q];
        let (u, c, d) = if fl > 0.0 { (w2[q], w1[q], w0[q]) } else { (wp[q], w0[q], w1[q]) };
        let v = fl * (face(u, c, d) - c);
        cr[q] = if fl == 0.0 { 0.0 } else { v };
    }
}

/// Row slices for [`cell_rows`], from the row's first cell `c`: the
/// velocity fluxes on its high and low e-faces, their deferred
/// corrections, the voidage at `c` and its e-neighbours.
struct CellRows<'a> {
    fh: &'a [f64],
    fl: &'a [f64],
    ch: &'a [f64],
    cl: &'a [f64],
    e0: &'a [f64],
    eh: &'a [f64],
    el: &'a [f64],
}

/// The e-direction terms of the cells `q0..q1` of a row: upwind
/// convection and bed diffusion through the faces to the high (`HI`) and
/// low (`LO`) neighbours where they are inside the domain (a wall, inflow
/// or outflow face is left to the boundary pass), the deferred correction
/// into the right-hand side. `(rho, he, d_ab)` in kg/m^3, m, m^2/s. The
/// expressions of the cell-by-cell form, in the same order.
#[inline(always)]
fn cell_rows<const HI: bool, const LO: bool>(
    r: &CellRows,
    (rho, he, d_ab): (f64, f64, f64),
    q0: usize,
    q1: usize,
    [ho, lw, dg, rh]: &mut [&mut [f64]; 4],
) {
    let rg = q0..q1;
    let m = q1 - q0;
    let (fhr, flr, ch, cl) = (&r.fh[rg.clone()], &r.fl[rg.clone()], &r.ch[rg.clone()], &r.cl[rg.clone()]);
    let (e0, eh, el) = (&r.e0[rg.clone()], &r.eh[rg.clone()], &r.el[rg.clone()]);
    let (ho, lw, dg, rh) = (&mut ho[rg.clone()], &mut lw[rg.clone()], &mut dg[rg.clone()], &mut rh[rg]);
    for q in 0..m {
        let fh = rho * fhr[q];
        let fl = rho * flr[q];
        let mut diag = 0.0;
        let b = -(ch[q] - cl[q]) / he;
        if HI {
            let dd = rho * dbed_zehner_schluender(d_ab, 0.5 * (e0[q] + eh[q])) / (he * he);
            ho[q] = (-fh).max(0.0) / he + dd;
            diag += fh.max(0.0) / he + dd;
        } else {
            ho[q] = 0.0;
        }
        if LO {
            let dd = rho * dbed_zehner_schluender(d_ab, 0.5 * (e0[q] + el[q])) / (he * he);
            lw[q] = fl.max(0.0) / he + dd;
            diag += (-fl).max(0.0) / he + dd;
        } else {
            lw[q] = 0.0;
        }
        dg[q] += diag;
        rh[q] += b;
    }
}
