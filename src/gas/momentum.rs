//! The momentum predictor of one velocity component on its staggered
//! control volume (the face of the MAC grid), per unit volume:
//! ```text
//! rho (eps_f^{n+1} u* - eps_f^n u^n) / dt + div(F u*)_upwind + K u*
//!     - div(eps mu grad u*) = -eps_f^{n+1} grad p^n + eps_f^{n+1} rho g + f
//!     - div(F (u_HO - u_UW))^n + [transposed and dilatational stress]^n
//! ```
//! `F` are mass fluxes on the control-volume faces: means of the two cell
//! fluxes `rho eps_f u` (at time n) that meet there, so the momentum control
//! volume sees the mean of the continuity of its two cells.

use super::{convection::face_value, inside, unknown_box, GasParams, TangentialSigns};
use crate::grid::{Boundaries, Field, Grid, Side};
use crate::linsolve::Stencil7;

pub(super) struct Ctx<'a> {
    pub g: &'a Grid,
    pub bc: &'a Boundaries,
    pub params: &'a GasParams,
    pub u_old: &'a [Field; 3],
    pub p: &'a Field,
    pub eps_old: &'a Field,
    pub eps_new: &'a Field,
    /// `eps_f u` at time n on all faces.
    pub flux: &'a [Field; 3],
    pub drag: &'a Field,
    pub force: &'a Field,
    /// `div u^n` per cell, ghost cells included (see [`divergence`]).
    pub div: &'a Field,
    pub tsign: &'a TangentialSigns,
}

/// `div u` per cell over the cell box grown by one layer (the momentum
/// control volumes of periodic directions reach one ghost cell), 1/s.
pub(super) fn divergence(g: &Grid, u: &[Field; 3], div: &mut Field) {
    let mut b = g.cell_box();
    for d in 0..3 {
        b.lo[d] -= 1;
        b.hi[d] += 1;
    }
    let (sx, sy, sz) = (g.stride(0), g.stride(1), g.stride(2));
    let [hx, hy, hz] = g.h;
    g.par_rows(&b, crate::linsolve::PAR_MIN, [&mut **div], |c0, [div], _: &mut [f64; 0]| {
        for (i, v) in div.iter_mut().enumerate() {
            let c = c0 + i;
            *v = (u[0][c + sx] - u[0][c]) / hx + (u[1][c + sy] - u[1][c]) / hy + (u[2][c + sz] - u[2][c]) / hz;
        }
    });
}

/// Mass flux (kg m^-2 s^-1) through the high face (direction `e`) of the
/// control volume of component `d` at face `f`.
#[inline]
fn cv_flux(ctx: &Ctx, d: usize, e: usize, f: usize) -> f64 {
    let g = ctx.g;
    let rho = ctx.params.rho;
    let sd = g.stride(d);
    let se = g.stride(e);
    if e == d {
        rho * 0.5 * (ctx.flux[d][f] + ctx.flux[d][f + sd])
    } else {
        rho * 0.5 * (ctx.flux[e][f - sd + se] + ctx.flux[e][f + se])
    }
}

/// The deferred-correction flux (explicit, at time n) of component `d`
/// through the high `e`-face of the control volume at face `f` (index `ie`
/// along `e`) carrying the mass flux `fl`: the higher-order face value less
/// the upwind one, zero where the stencil leaves the domain.
#[inline]
fn deferred(ctx: &Ctx, d: usize, e: usize, f: usize, ie: isize, fl: f64) -> f64 {
    let g = ctx.g;
    let se = g.stride(e);
    let is_d = e == d;
    let ud = &ctx.u_old[d];
    let (up, c, dn, iu, ic, idn) = if fl > 0.0 {
        (f.wrapping_sub(se), f, f + se, ie - 1, ie, ie + 1)
    } else {
        (f + 2 * se, f + se, f, ie + 2, ie + 1, ie)
    };
    let periodic = ctx.bc.periodic;
    let ok = inside(g, periodic, e, iu, is_d) && inside(g, periodic, e, ic, is_d) && inside(g, periodic, e, idn, is_d);
    if ok {
        fl * (face_value(ctx.params.scheme, ud[up], ud[c], ud[dn]) - ud[c])
    } else {
        0.0
    }
}

/// The force (N) on the gas of component `d` through the boundary of the
/// union of its control volumes, from every flux term of the predictor:
/// implicit upwind convection and viscous stress with the solved `ustar`,
/// the deferred correction and the transposed and dilatational stress at
/// time n. The interior fluxes of [`assemble`] cancel pairwise between
/// neighbouring control volumes (each face flux is computed once and enters
/// its two volumes with opposite signs), so the sum of the predictor over
/// all volumes is this force plus the volume terms (time, drag, pressure,
/// gravity, force); the momentum budget ([`super::budget`]) checks that.
/// The boundary runs through the centres of the first and last cells along
/// `d` (where the first and last unknown faces' volumes end) and along the
/// domain faces across, with the ghost values of the walls, inflows and
/// outflows as the assembly uses them. Periodic directions contribute none.
pub(super) fn boundary_force(ctx: &Ctx, d: usize, ustar: &Field) -> f64 {
    let g = ctx.g;
    let prm = ctx.params;
    let periodic = ctx.bc.periodic;
    let (mu, bx) = (prm.mu, unknown_box(g, periodic, d));
    let sd = g.stride(d);
    let hd = g.h[d];
    let (en, ud, u) = (ctx.eps_new, &ctx.u_old[d], ctx.u_old);
    let div = ctx.div;
    let mut force = 0.0;
    for e in 0..3 {
        if periodic[e] {
            continue;
        }
        let se = g.stride(e);
        let he = g.h[e];
        let area = g.cell_volume() / he;
        let is_d = e == d;
        let inv_h2 = mu / (he * he);
        let (lo_e, hi_e) = (bx.lo[e], bx.hi[e] - 1);
        g.for_each_in(&bx, |i, j, k, f| {
            let ie = [i, j, k][e];
            let (cm, cp) = (f - sd, f);
            if ie == lo_e {
                // The low face: the flux into the domain.
                let fl = cv_flux(ctx, d, e, f - se);
                let (dl, nb) = if is_d {
                    (inv_h2 * en[cm], ud[f - se])
                } else {
                    let s = ctx.tsign.get(d, Side::ALL[2 * e], [i, j, k]);
                    (inv_h2 * 0.25 * (en[cm] + en[cp] + en[cm - se] + en[cp - se]), s * ustar[f])
                };
                let phi = fl.max(0.0) * nb + fl.min(0.0) * ustar[f] - dl * he * (ustar[f] - nb) + deferred(ctx, d, e, f - se, ie - 1, fl);
                force += area * phi;
                if !is_d {
                    let tl = mu * 0.25 * (en[cm] + en[cp] + en[cm - se] + en[cp - se]) * (u[e][cp] - u[e][cm]) / hd;
                    force -= area * tl;
                }
            }
            if ie == hi_e {
                // The high face: the flux out of the domain.
                let fh = cv_flux(ctx, d, e, f);
                let (dh, nb) = if is_d {
                    (inv_h2 * en[cp], ud[f + se])
                } else {
                    let s = ctx.tsign.get(d, Side::ALL[2 * e + 1], [i, j, k]);
                    (inv_h2 * 0.25 * (en[cm] + en[cp] + en[cm + se] + en[cp + se]), s * ustar[f])
                };
                let phi = fh.max(0.0) * ustar[f] + fh.min(0.0) * nb - dh * he * (nb - ustar[f]) + deferred(ctx, d, e, f, ie, fh);
                force -= area * phi;
                if !is_d {
                    let th = mu * 0.25 * (en[cm] + en[cp] + en[cm + se] + en[cp + se]) * (u[e][cp + se] - u[e][cm + se]) / hd;
                    force += area * th;
                }
            }
            if is_d {
                // The dilatational and normal stress at the two end cells.
                let tdd = |c: usize| mu * en[c] * ((ud[c + sd] - ud[c]) / hd - 2.0 / 3.0 * div[c]);
                if ie == lo_e {
                    force -= area * tdd(cm);
                }
                if ie == hi_e {
                    force += area * tdd(cp);
                }
            }
        });
    }
    force
}

/// The `n` entries of `a` from `o` on.
#[inline(always)]
fn sub(n: usize, a: &[f64], o: usize) -> &[f64] {
    &a[o..o + n]
}

/// Assemble the system of component `d` into `op` and `rhs`; `corr` is
/// scratch for the deferred-correction fluxes.
pub(super) fn assemble(ctx: &Ctx, d: usize, op: &mut Stencil7, rhs: &mut Field, corr: &mut Field, cvf: &mut Field) {
    let g = ctx.g;
    let prm = ctx.params;
    let periodic = ctx.bc.periodic;
    let (rho, mu, dt) = (prm.rho, prm.mu, prm.dt);
    let bx = unknown_box(g, periodic, d);
    op.unknowns = bx;
    op.periodic = periodic;
    let sd = g.stride(d);
    let hd = g.h[d];
    let (eo, en, ud) = (ctx.eps_old, ctx.eps_new, &ctx.u_old[d]);
    let gd = prm.gravity[d];
    let div = ctx.div;
    // Time, drag, pressure, body forces and the dilatational stress. The
    // loops run row by row ([`Grid::par_rows`]), by z-planes in parallel on
    // large grids, each entry the same expression in the same order as the
    // cell-by-cell form they replace (the same bits, for any thread count):
    // the neighbours of a row are rows of the same length, so the entries
    // are read without per-entry index arithmetic and bounds checks.
    let par = crate::linsolve::PAR_MIN;
    let (drag, force, p) = (&ctx.drag[..], &ctx.force[..], &ctx.p[..]);
    g.par_rows(&bx, par, [&mut op.diag[..], &mut rhs[..]], |c0, [dg, rh], _: &mut [f64; 0]| {
        let n = dg.len();
        let (cm0, cp0) = (c0 - sd, c0);
        let (eom, eop, enm, enp) = (sub(n, eo, cm0), sub(n, eo, cp0), sub(n, en, cm0), sub(n, en, cp0));
        let (ulo, uf, uhi) = (sub(n, ud, cm0), sub(n, ud, cp0), sub(n, ud, cp0 + sd));
        let (dvm, dvp, pm, pp) = (sub(n, div, cm0), sub(n, div, cp0), sub(n, p, cm0), sub(n, p, cp0));
        let (kd, fo) = (sub(n, drag, c0), sub(n, force, c0));
        for q in 0..n {
            let efo = 0.5 * (eom[q] + eop[q]);
            let efn = 0.5 * (enm[q] + enp[q]);
            dg[q] = rho * efn / dt + kd[q];
            // tdd(c) = mu en[c] ((ud[c + sd] - ud[c]) / hd - 2/3 div[c]) at cp and cm.
            let tdd_p = mu * enp[q] * ((uhi[q] - uf[q]) / hd - 2.0 / 3.0 * dvp[q]);
            let tdd_m = mu * enm[q] * ((uf[q] - ulo[q]) / hd - 2.0 / 3.0 * dvm[q]);
            rh[q] = rho * efo * uf[q] / dt - efn * (pp[q] - pm[q]) / hd + efn * rho * gd + fo[q] + (tdd_p - tdd_m) / hd;
        }
    });
    // No clearing of the neighbour coefficients: the loops over e below
    // set lo[e] and hi[e] at every unknown, and the solver reads no other.
    for e in 0..3 {
        let se = g.stride(e);
        let he = g.h[e];
        let is_d = e == d;
        // Deferred-correction fluxes on the high CV faces of f - se .. f.
        let mut cb = bx;
        cb.lo[e] -= 1;
        g.par_rows(&cb, par, [&mut cvf[..], &mut corr[..]], |c0, [fv, cr], _: &mut [f64; 0]| {
            let [i0, j, k] = g.ijk(c0);
            for (q, (fq, cq)) in fv.iter_mut().zip(cr.iter_mut()).enumerate() {
                let f = c0 + q;
                let fl = cv_flux(ctx, d, e, f);
                *fq = fl;
                *cq = deferred(ctx, d, e, f, [i0 + q as isize, j, k][e], fl);
            }
        });
        let ne = g.n[e] as isize;
        let inv_h2 = mu / (he * he);
        let (cvf, corr) = (&cvf[..], &corr[..]);
        let ue = &ctx.u_old[e][..];
        g.par_rows(
            &bx,
            par,
            [&mut op.hi[e][..], &mut op.lo[e][..], &mut op.diag[..], &mut rhs[..]],
            |c0, [ho, lw, dg, rh], _: &mut [f64; 0]| {
                let n = ho.len();
                let [i0, j, k] = g.ijk(c0);
                let (cm0, cp0) = (c0 - sd, c0);
                let (fhr, flr, crh, crl) = (sub(n, cvf, c0), sub(n, cvf, c0 - se), sub(n, corr, c0), sub(n, corr, c0 - se));
                let (enm, enp) = (sub(n, en, cm0), sub(n, en, cp0));
                for q in 0..n {
                    let (i, f) = (i0 + q as isize, c0 + q);
                    let ie = [i, j, k][e];
                    let (fh, fl) = (fhr[q], flr[q]);
                    let (dh, dl) = if is_d {
                        (inv_h2 * enp[q], inv_h2 * enm[q])
                    } else {
                        let (cm, cp) = (cm0 + q, cp0 + q);
                        (
                            inv_h2 * 0.25 * (en[cm] + en[cp] + en[cm + se] + en[cp + se]),
                            inv_h2 * 0.25 * (en[cm] + en[cp] + en[cm - se] + en[cp - se]),
                        )
                    };
                    let mut hi = (-fh).max(0.0) / he + dh;
                    let mut lo = fl.max(0.0) / he + dl;
                    let mut diag = fh.max(0.0) / he + dh + (-fl).max(0.0) / he + dl;
                    let mut b = -(crh[q] - crl[q]) / he;
                    if !is_d {
                        // Transposed stress: d/de (eps mu du_e/dd) on the CV's e-edges.
                        let (cm, cp) = (cm0 + q, cp0 + q);
                        let th = mu * 0.25 * (en[cm] + en[cp] + en[cm + se] + en[cp + se]) * (ue[cp + se] - ue[cm + se]) / hd;
                        let tl = mu * 0.25 * (en[cm] + en[cp] + en[cm - se] + en[cp - se]) * (ue[cp] - ue[cm]) / hd;
                        b += (th - tl) / he;
                    }
                    if !periodic[e] {
                        if is_d {
                            // Neighbours that are boundary faces: known values.
                            if ie + 1 == ne {
                                b += hi * ud[f + se];
                                hi = 0.0;
                            }
                            if ie - 1 == 0 {
                                b += lo * ud[f - se];
                                lo = 0.0;
                            }
                        } else {
                            // Neighbours that are ghosts: fold the reflection into the diagonal.
                            if ie + 1 == ne {
                                diag -= ctx.tsign.get(d, Side::ALL[2 * e + 1], [i, j, k]) * hi;
                                hi = 0.0;
                            }
                            if ie == 0 {
                                diag -= ctx.tsign.get(d, Side::ALL[2 * e], [i, j, k]) * lo;
                                lo = 0.0;
                            }
                        }
                    }
                    ho[q] = hi;
                    lw[q] = lo;
                    dg[q] += diag;
                    rh[q] += b;
                }
            },
        );
    }
}
