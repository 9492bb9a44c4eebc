//! The contact stage: pair forces over the Verlet list, wall forces, and the
//! gather of pair forces onto particles.
//!
//! Dispatch on the contact law happens once per stage (`match` in
//! [`super::Dem`]); the kernels here are generic over [`ContactLaw`].
//!
//! ## The impulse window (`windowed` contact integration)
//! The force evaluated at step time `t_k` acts over the window
//! `[t_k - dt/2, t_k + dt/2]`. Near the start or end of a contact the overlap
//! changes sign inside that window. With the signed overlap `psi` at `t_k` and
//! the normal approach rate `u`, the overlap over the window ranges over
//! `[psi - |u| dt/2, psi + |u| dt/2] = [lo, hi]`. If `lo >= 0` the whole window
//! is in contact and the law is evaluated at `psi`. If `hi <= 0` there is no
//! contact. Otherwise the contact lasts the fraction `f = hi / (|u| dt)` of
//! the window with mean overlap `hi / 2`: the law is evaluated there and its
//! force scaled by `f` (the tangential spring grows by `v_t f dt`). For the
//! linear law this is the exact window average of a linearly varying
//! overlap, so the restitution loses its O(dt) dependence on where the
//! contact starts relative to the step grid. Pairs that are a little apart
//! at `t_k` (`psi < 0 < hi`) already feel the part of the contact that falls
//! in their window.

use super::integrate::kick_one;
use super::neighbor::{PairList, PairOut, B_SIDE};
use super::particles::Particles;
use super::walls::Wall;
use crate::closures::contact::{ContactInput, ContactLaw, TangentialRule, Vec3};
use rayon::prelude::*;

/// Pair statistics of one force evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactStats {
    /// Contacts with positive overlap.
    pub contacts: usize,
    /// Largest overlap over the smaller radius.
    pub max_overlap_ratio: f64,
    /// Pair (ids) with the largest overlap ratio.
    pub worst: Option<(u64, u64)>,
}

const PAIR_CHUNK: usize = 2048;

/// Fraction of the impulse window in contact and the overlap to evaluate the
/// law at, for signed overlap `psi` (m) and approach rate `u` (m/s); `None`
/// when out of contact. Without the window: in contact iff `psi > 0`.
#[inline(always)]
pub fn window(psi: f64, u: f64, dt: f64, windowed: bool) -> Option<(f64, f64)> {
    if !windowed {
        return if psi > 0.0 { Some((1.0, psi)) } else { None };
    }
    let half = 0.5 * u.abs() * dt;
    let hi = psi + half;
    if hi <= 0.0 {
        None
    } else if psi - half >= 0.0 {
        Some((1.0, psi))
    } else {
        Some((hi / (2.0 * half), 0.5 * hi))
    }
}

/// Compute every pair's force into the list (and update its spring).
///
/// `reach` (m) bounds how far apart two particles may be and still touch
/// inside the impulse window: twice the largest speed times `dt/2`.
pub fn pair_forces<L: ContactLaw>(law: &L, p: &Particles, list: &mut PairList, dt: f64, windowed: bool, reach: f64) -> ContactStats {
    let (a, b) = (&list.a, &list.b);
    // `classic` is LIGGGHTS's scheme throughout: its tangential rule and its
    // lever arm R - delta/2.
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let stats: Vec<ContactStats> = list
        .out
        .par_chunks_mut(PAIR_CHUNK)
        .zip(list.hist.par_chunks_mut(PAIR_CHUNK))
        .enumerate()
        .map(|(c, (out, hist))| {
            let mut st = ContactStats::default();
            let k0 = c * PAIR_CHUNK;
            for k in 0..out.len() {
                let ia = a[k0 + k] as usize;
                let ib = b[k0 + k] as usize;
                let d = p.x[ib] - p.x[ia];
                let ra = p.radius[ia];
                let rb = p.radius[ib];
                let sum = ra + rb;
                let dist2 = d.norm_squared();
                let touch = sum + reach;
                let contact = if dist2 >= touch * touch {
                    None
                } else {
                    let dist = dist2.sqrt();
                    let n = d / dist;
                    let psi = sum - dist;
                    let h = if windowed { 0.0 } else { 0.5 * psi };
                    let v_ab = p.vp[ia] - p.vp[ib] + ((ra - h) * p.wp[ia] + (rb - h) * p.wp[ib]).cross(&n);
                    let u = v_ab.dot(&n);
                    window(psi, u, dt, windowed).map(|(frac, delta)| (frac, delta, n, v_ab, u, h))
                };
                let Some((frac, delta, n, v_ab, u, h)) = contact else {
                    out[k] = PairOut::default();
                    hist[k] = Vec3::zeros();
                    continue;
                };
                let v_n = n * u;
                let input = ContactInput {
                    delta,
                    n,
                    v_n,
                    v_t: v_ab - v_n,
                    m_eff: 1.0 / (p.inv_mass[ia] + p.inv_mass[ib]),
                    r_eff: ra * rb / sum,
                    dt: dt * frac,
                    rule,
                };
                let o = law.force(&input, &mut hist[k]);
                out[k] = PairOut {
                    force: frac * o.force,
                    arm: frac * n.cross(&o.f_t),
                    arm_cut: h,
                };
                st.contacts += 1;
                let ratio = delta / ra.min(rb);
                if ratio > st.max_overlap_ratio {
                    st.max_overlap_ratio = ratio;
                    st.worst = Some((p.id[ia], p.id[ib]));
                }
            }
            st
        })
        .collect();
    merge_stats(stats)
}

fn merge_stats(stats: Vec<ContactStats>) -> ContactStats {
    let mut total = ContactStats::default();
    for s in stats {
        total.contacts += s.contacts;
        if s.max_overlap_ratio > total.max_overlap_ratio {
            total.max_overlap_ratio = s.max_overlap_ratio;
            total.worst = s.worst;
        }
    }
    total
}

/// What acts on every particle besides contacts.
#[derive(Debug, Clone, Copy)]
pub struct BodyForces<'a> {
    /// Gravity, m/s^2.
    pub gravity: Vec3,
    /// Extra force per particle (fluid forces), N; empty for none.
    pub external: &'a [Vec3],
    /// Largest particle speed, m/s (bounds the impulse-window reach).
    pub max_speed: f64,
}

/// The per-particle pass: body forces, the gather of pair forces and torques
/// (in partner-id order), particle–wall contacts, and, with `kick`, the
/// second half kick, all in one pass over the particles. `wall_hist` holds
/// one spring per particle and wall (`i * max(1, walls.len()) + w`). Returns the wall
/// contact statistics.
#[allow(clippy::too_many_arguments)]
pub fn particle_forces<L: ContactLaw>(
    law: &L,
    p: &mut Particles,
    list: &PairList,
    walls: &[Wall],
    wall_hist: &mut [Vec3],
    body: BodyForces,
    dt: f64,
    windowed: bool,
    kick: bool,
) -> ContactStats {
    let nw = walls.len();
    let (outs, start, adj) = (&list.out, &list.start, &list.adj);
    let (x, vp, wp, radius, mass, inv_mass, inv_inertia, id) = (&p.x, &p.vp, &p.wp, &p.radius, &p.mass, &p.inv_mass, &p.inv_inertia, &p.id);
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    // How far from a wall the impulse window can still reach: the largest
    // speed times dt/2.
    let wall_reach = if windowed { 0.5 * body.max_speed * dt } else { 0.0 };
    // One slot per wall and particle, at least one (so the chunks line up).
    let stride = nw.max(1);
    debug_assert_eq!(wall_hist.len(), p.f.len() * stride);
    let stats: Vec<ContactStats> =
        p.f.par_chunks_mut(PAIR_CHUNK)
            .zip(p.t.par_chunks_mut(PAIR_CHUNK))
            .zip(p.v.par_chunks_mut(PAIR_CHUNK).zip(p.w.par_chunks_mut(PAIR_CHUNK)))
            .zip(wall_hist.par_chunks_mut(PAIR_CHUNK * stride))
            .enumerate()
            .map(|(c, (((fc, tc), (vc, wc)), hc))| {
                let mut st = ContactStats::default();
                let i0 = c * PAIR_CHUNK;
                for k in 0..fc.len() {
                    let i = i0 + k;
                    if inv_mass[i] == 0.0 {
                        fc[k] = Vec3::zeros();
                        tc[k] = Vec3::zeros();
                        continue;
                    }
                    let r = radius[i];
                    let mut f = mass[i] * body.gravity;
                    if !body.external.is_empty() {
                        f += body.external[i];
                    }
                    let mut t = Vec3::zeros();
                    for &e in &adj[start[i] as usize..start[i + 1] as usize] {
                        let o = &outs[(e & !B_SIDE) as usize];
                        if e & B_SIDE != 0 {
                            f -= o.force;
                        } else {
                            f += o.force;
                        }
                        t += (r - o.arm_cut) * o.arm;
                    }
                    {
                        for (iw, wall) in walls.iter().enumerate() {
                            let h = &mut hc[k * stride + iw];
                            let psi = r - wall.distance(&x[i]);
                            // Beyond what the impulse window can reach: no contact.
                            if psi < -wall_reach {
                                *h = Vec3::zeros();
                                continue;
                            }
                            let n = -wall.normal;
                            let arm = if windowed { r } else { r - 0.5 * psi };
                            let v_ab = vp[i] + (arm * wp[i]).cross(&n);
                            let u = v_ab.dot(&n);
                            let contact = if wall.covers(&x[i]) { window(psi, u, dt, windowed) } else { None };
                            let Some((frac, delta)) = contact else {
                                *h = Vec3::zeros();
                                continue;
                            };
                            let v_n = n * u;
                            let input = ContactInput {
                                delta,
                                n,
                                v_n,
                                v_t: v_ab - v_n,
                                m_eff: 1.0 / inv_mass[i],
                                r_eff: r,
                                dt: dt * frac,
                                rule,
                            };
                            let o = law.force(&input, h);
                            f += frac * o.force;
                            t += frac * arm * n.cross(&o.f_t);
                            st.contacts += 1;
                            let ratio = delta / r;
                            if ratio > st.max_overlap_ratio {
                                st.max_overlap_ratio = ratio;
                                st.worst = Some((id[i], u64::MAX));
                            }
                        }
                    }
                    fc[k] = f;
                    tc[k] = t;
                    if kick {
                        kick_one(&mut vc[k], &mut wc[k], &f, &t, inv_mass[i], inv_inertia[i], dt);
                    }
                }
                st
            })
            .collect();
    merge_stats(stats)
}
