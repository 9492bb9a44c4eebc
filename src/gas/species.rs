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

use super::{convection::face_value, dbed_zehner_schluender, inside, Gas};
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
    g.par_for_each_in(&g.cell_box(), par, [&mut op.diag, &mut *rhs], |_, _, _, c, out| {
        out.set(0, c, rho * en[c] / dt + sink_coef[c]);
        out.set(1, c, rho * eo[c] * w[c] / dt - sink_rate[c]);
    });
    for e in 0..3 {
        let se = g.stride(e);
        let he = g.h[e];
        let ne = g.n[e] as isize;
        let flux = &gas.flux[e];
        // Deferred-correction fluxes on interior (and periodic) faces.
        let mut fb = g.cell_box();
        fb.hi[e] += 1;
        g.par_for_each_in(&fb, par, [&mut *corr], |i, j, k, f, out| {
            let ie = [i, j, k][e];
            let interior = periodic[e] || (ie > 0 && ie < ne);
            let fl = rho * flux[f];
            out.set(0, f, 0.0);
            if !interior || fl == 0.0 {
                return;
            }
            let (up, c, dn, iu) = if fl > 0.0 {
                (f - 2 * se, f - se, f, ie - 2)
            } else {
                (f + se, f, f - se, ie + 1)
            };
            if inside(g, periodic, e, iu, false) {
                out.set(0, f, fl * (face_value(scheme, w[up], w[c], w[dn]) - w[c]));
            }
        });
        let corr = &*corr;
        let d_ab = sp.d_ab;
        g.par_for_each_in(
            &g.cell_box(),
            par,
            [&mut op.hi[e], &mut op.lo[e], &mut op.diag, &mut *rhs],
            |i, j, k, c, out| {
                let ie = [i, j, k][e];
                let fh = rho * flux[c + se];
                let fl = rho * flux[c];
                let mut diag = 0.0;
                let b = -(corr[c + se] - corr[c]) / he;
                if periodic[e] || ie + 1 < ne {
                    let dd = rho * dbed_zehner_schluender(d_ab, 0.5 * (en[c] + en[c + se])) / (he * he);
                    out.set(0, c, (-fh).max(0.0) / he + dd);
                    diag += fh.max(0.0) / he + dd;
                } else {
                    out.set(0, c, 0.0);
                }
                if periodic[e] || ie > 0 {
                    let dd = rho * dbed_zehner_schluender(d_ab, 0.5 * (en[c] + en[c - se])) / (he * he);
                    out.set(1, c, fl.max(0.0) / he + dd);
                    diag += (-fl).max(0.0) / he + dd;
                } else {
                    out.set(1, c, 0.0);
                }
                out.set(2, c, out.get(2, c) + diag);
                out.set(3, c, out.get(3, c) + b);
            },
        );
    }
    // Boundary faces.
    let bc = &gas.bc;
    let flux = &gas.flux;
    let d_ab = sp.d_ab;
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
