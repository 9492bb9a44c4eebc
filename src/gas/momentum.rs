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

use super::convection::{face_value, with_face_value};
use super::{inside, plain_range, sub, unknown_box, GasParams, TangentialSigns};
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
        let ne = g.n[e] as isize;
        // Deferred-correction fluxes on the high CV faces of f - se .. f.
        // Volumes whose upwind stencil lies inside the domain for either
        // sign of the flux (indices ie - 1 to ie + 2 along e) run as one
        // loop over the row, without boundary tests ([`deferred_run`]);
        // the others through [`deferred`]. The same expressions either way.
        let mut cb = bx;
        cb.lo[e] -= 1;
        let lim = ne + is_d as isize;
        // The two cell fluxes of `cv_flux` at the volume of face `f`:
        // `flux[d]` at `f` and `f + sd`, or `flux[e]` at `f - sd + se` and `f + se`.
        let (fl_e, hi_of) = if is_d { (&ctx.flux[d], sd) } else { (&ctx.flux[e], se) };
        g.par_rows(&cb, par, [&mut cvf[..], &mut corr[..]], |c0, [fv, cr], _: &mut [f64; 0]| {
            let n = fv.len();
            let [i0, j, k] = g.ijk(c0);
            let (qa, qb) = plain_range(n, e, [i0, j, k], periodic[e], 1, lim - 3);
            for q in (0..qa).chain(qb..n) {
                let f = c0 + q;
                let fl = cv_flux(ctx, d, e, f);
                fv[q] = fl;
                cr[q] = deferred(ctx, d, e, f, [i0 + q as isize, j, k][e], fl);
            }
            let (a, m) = (c0 + qa, qb - qa);
            let rows = DeferredRows {
                fa: sub(m, fl_e, if is_d { a } else { a - sd + se }),
                fb: sub(m, fl_e, a + hi_of),
                um: sub(m, ud, a - se),
                u0: sub(m, ud, a),
                u1: sub(m, ud, a + se),
                u2: sub(m, ud, a + 2 * se),
            };
            let (fv, cr) = (&mut fv[qa..qb], &mut cr[qa..qb]);
            with_face_value!(prm.scheme, |face| deferred_run(prm.rho, &rows, fv, cr, face));
        });
        let inv_h2 = mu / (he * he);
        let (cvf, corr) = (&cvf[..], &corr[..]);
        let ue = &ctx.u_old[e][..];
        let kc = MainConst { inv_h2, he, hd, mu };
        // The unknowns without a boundary neighbour along e (is_d: faces
        // 2 ..= ne - 2; otherwise cells 1 ..= ne - 2) as one loop per row.
        let lo_plain = if is_d { 2 } else { 1 };
        g.par_rows(
            &bx,
            par,
            [&mut op.hi[e][..], &mut op.lo[e][..], &mut op.diag[..], &mut rhs[..]],
            |c0, out, _: &mut [f64; 0]| {
                let n = out[0].len();
                let [i0, j, k] = g.ijk(c0);
                let (cm0, cp0) = (c0 - sd, c0);
                let r = MainRows {
                    fh: sub(n, cvf, c0),
                    fl: sub(n, cvf, c0 - se),
                    crh: sub(n, corr, c0),
                    crl: sub(n, corr, c0 - se),
                    enm: sub(n, en, cm0),
                    enp: sub(n, en, cp0),
                    enm_h: sub(n, en, cm0 + se),
                    enp_h: sub(n, en, cp0 + se),
                    enm_l: sub(n, en, cm0 - se),
                    enp_l: sub(n, en, cp0 - se),
                    ue_ph: sub(n, ue, cp0 + se),
                    ue_mh: sub(n, ue, cm0 + se),
                    ue_p: sub(n, ue, cp0),
                    ue_m: sub(n, ue, cm0),
                    ud_h: sub(n, ud, c0 + se),
                    ud_l: sub(n, ud, c0 - se),
                };
                let sign = |q: usize, s: usize| ctx.tsign.get(d, Side::ALL[2 * e + s], [i0 + q as isize, j, k]);
                // Which boundary neighbours the unknown at ie has (high, low).
                let ends = |ie: isize| {
                    if periodic[e] {
                        (false, false)
                    } else if is_d {
                        (ie + 1 == ne, ie - 1 == 0)
                    } else {
                        (ie + 1 == ne, ie == 0)
                    }
                };
                let mut run = |q0: usize, q1: usize, (hb, lb): (bool, bool)| {
                    let o = &mut *out;
                    match (is_d, hb, lb) {
                        (true, false, false) => main_rows::<true, false, false>(&r, &kc, q0, q1, sign, o),
                        (true, true, false) => main_rows::<true, true, false>(&r, &kc, q0, q1, sign, o),
                        (true, false, true) => main_rows::<true, false, true>(&r, &kc, q0, q1, sign, o),
                        (true, true, true) => main_rows::<true, true, true>(&r, &kc, q0, q1, sign, o),
                        (false, false, false) => main_rows::<false, false, false>(&r, &kc, q0, q1, sign, o),
                        (false, true, false) => main_rows::<false, true, false>(&r, &kc, q0, q1, sign, o),
                        (false, false, true) => main_rows::<false, false, true>(&r, &kc, q0, q1, sign, o),
                        (false, true, true) => main_rows::<false, true, true>(&r, &kc, q0, q1, sign, o),
                    }
                };
                if e == 0 {
                    let (qa, qb) = plain_range(n, e, [i0, j, k], periodic[e], lo_plain, ne - 2);
                    for q in (0..qa).chain(qb..n) {
                        run(q, q + 1, ends(i0 + q as isize));
                    }
                    run(qa, qb, (false, false));
                } else {
                    run(0, n, ends([i0, j, k][e]));
                }
            },
        );
    }
}

/// Row slices for [`deferred_run`]: the two cell fluxes whose mean is the
/// CV-face flux ([`cv_flux`]) and the transported component at faces
/// `f - se`, `f`, `f + se`, `f + 2 se`.
struct DeferredRows<'a> {
    fa: &'a [f64],
    fb: &'a [f64],
    um: &'a [f64],
    u0: &'a [f64],
    u1: &'a [f64],
    u2: &'a [f64],
}

/// [`cv_flux`] and [`deferred`] over a run of volumes whose upwind stencils
/// are inside for either flux sign (`face`: the scheme's face value, from
/// [`with_face_value`]): both candidate stencils are read and one
/// selected, so the loop has no branches left and runs as vector code.
#[inline(always)]
fn deferred_run(rho: f64, r: &DeferredRows, fv: &mut [f64], cr: &mut [f64], face: impl Fn(f64, f64, f64) -> f64) {
    let m = fv.len();
    let (fa, fb, um, u0, u1, u2) = (&r.fa[..m], &r.fb[..m], &r.um[..m], &r.u0[..m], &r.u1[..m], &r.u2[..m]);
    let cr = &mut cr[..m];
    for q in 0..m {
        let fl = rho * 0.5 * (fa[q] + fb[q]);
        fv[q] = fl;
        let up = if fl > 0.0 { (um[q], u0[q], u1[q]) } else { (u2[q], u1[q], u0[q]) };
        cr[q] = fl * (face(up.0, up.1, up.2) - up.1);
    }
}

/// Row slices for [`main_rows`], from the row's first unknown face `f`
/// (its control volume between cells `cm = f - sd` and `cp = f`): the
/// CV-face fluxes and deferred corrections at the high and low e-faces,
/// the voidage at `cm`, `cp` and their e-neighbours, the e-component at
/// the faces of the transposed stress and the component's own values at
/// `f +/- se` (the known boundary values).
struct MainRows<'a> {
    fh: &'a [f64],
    fl: &'a [f64],
    crh: &'a [f64],
    crl: &'a [f64],
    enm: &'a [f64],
    enp: &'a [f64],
    enm_h: &'a [f64],
    enp_h: &'a [f64],
    enm_l: &'a [f64],
    enp_l: &'a [f64],
    ue_ph: &'a [f64],
    ue_mh: &'a [f64],
    ue_p: &'a [f64],
    ue_m: &'a [f64],
    ud_h: &'a [f64],
    ud_l: &'a [f64],
}

/// `mu / he^2` (Pa s / m^2), `he`, `hd` (m), `mu` (Pa s).
struct MainConst {
    inv_h2: f64,
    he: f64,
    hd: f64,
    mu: f64,
}

/// The e-direction terms of the unknowns `q0..q1` of a row: upwind
/// convection and diffusion into `hi`, `lo` and the diagonal, the deferred
/// correction and (across, `!IS_D`) the transposed stress into the
/// right-hand side; `HB` / `LB`: the high / low neighbour along e is a
/// boundary (a known face value when `IS_D`, a reflected ghost otherwise,
/// with the sign `sign(q, 1)` / `sign(q, 0)`). The expressions of the
/// entry-by-entry form, in the same order.
#[inline(always)]
fn main_rows<const IS_D: bool, const HB: bool, const LB: bool>(
    r: &MainRows,
    k: &MainConst,
    q0: usize,
    q1: usize,
    sign: impl Fn(usize, usize) -> f64,
    [ho, lw, dg, rh]: &mut [&mut [f64]; 4],
) {
    let MainConst { inv_h2, he, hd, mu } = *k;
    let rg = q0..q1;
    let m = q1 - q0;
    let (fhr, flr, crh, crl) = (&r.fh[rg.clone()], &r.fl[rg.clone()], &r.crh[rg.clone()], &r.crl[rg.clone()]);
    let (enm, enp, enm_h, enp_h) = (&r.enm[rg.clone()], &r.enp[rg.clone()], &r.enm_h[rg.clone()], &r.enp_h[rg.clone()]);
    let (enm_l, enp_l, ue_ph, ue_mh) = (
        &r.enm_l[rg.clone()],
        &r.enp_l[rg.clone()],
        &r.ue_ph[rg.clone()],
        &r.ue_mh[rg.clone()],
    );
    let (ue_p, ue_m, ud_h, ud_l) = (&r.ue_p[rg.clone()], &r.ue_m[rg.clone()], &r.ud_h[rg.clone()], &r.ud_l[rg.clone()]);
    let (ho, lw, dg, rh) = (&mut ho[rg.clone()], &mut lw[rg.clone()], &mut dg[rg.clone()], &mut rh[rg]);
    for q in 0..m {
        let (fh, fl) = (fhr[q], flr[q]);
        // The four cells around each e-edge of the CV (across only).
        let s_h = enm[q] + enp[q] + enm_h[q] + enp_h[q];
        let s_l = enm[q] + enp[q] + enm_l[q] + enp_l[q];
        let (dh, dl) = if IS_D {
            (inv_h2 * enp[q], inv_h2 * enm[q])
        } else {
            (inv_h2 * 0.25 * s_h, inv_h2 * 0.25 * s_l)
        };
        let mut hi = (-fh).max(0.0) / he + dh;
        let mut lo = fl.max(0.0) / he + dl;
        let mut diag = fh.max(0.0) / he + dh + (-fl).max(0.0) / he + dl;
        let mut b = -(crh[q] - crl[q]) / he;
        if !IS_D {
            // Transposed stress: d/de (eps mu du_e/dd) on the CV's e-edges.
            let th = mu * 0.25 * s_h * (ue_ph[q] - ue_mh[q]) / hd;
            let tl = mu * 0.25 * s_l * (ue_p[q] - ue_m[q]) / hd;
            b += (th - tl) / he;
        }
        if IS_D {
            // Neighbours that are boundary faces: known values.
            if HB {
                b += hi * ud_h[q];
                hi = 0.0;
            }
            if LB {
                b += lo * ud_l[q];
                lo = 0.0;
            }
        } else {
            // Neighbours that are ghosts: fold the reflection into the diagonal.
            if HB {
                diag -= sign(q0 + q, 1) * hi;
                hi = 0.0;
            }
            if LB {
                diag -= sign(q0 + q, 0) * lo;
                lo = 0.0;
            }
        }
        ho[q] = hi;
        lw[q] = lo;
        dg[q] += diag;
        rh[q] += b;
    }
}
