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

use super::neighbor::{PairList, B_SIDE};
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
        .force
        .par_chunks_mut(PAIR_CHUNK)
        .zip(list.torque_arm.par_chunks_mut(PAIR_CHUNK))
        .zip(list.hist.par_chunks_mut(PAIR_CHUNK).zip(list.arm_cut.par_chunks_mut(PAIR_CHUNK)))
        .enumerate()
        .map(|(c, ((force, arm), (hist, cut)))| {
            let mut st = ContactStats::default();
            let k0 = c * PAIR_CHUNK;
            for k in 0..force.len() {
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
                    force[k] = Vec3::zeros();
                    arm[k] = Vec3::zeros();
                    hist[k] = Vec3::zeros();
                    cut[k] = 0.0;
                    continue;
                };
                cut[k] = h;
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
                let out = law.force(&input, &mut hist[k]);
                force[k] = frac * out.force;
                arm[k] = frac * n.cross(&out.f_t);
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

/// Add each particle's pair forces and torques (in partner-id order) to `f`, `t`.
pub fn gather(p: &mut Particles, list: &PairList) {
    let (force, arm, cut, start, adj) = (&list.force, &list.torque_arm, &list.arm_cut, &list.start, &list.adj);
    let radius = &p.radius;
    p.f.par_iter_mut().zip(p.t.par_iter_mut()).enumerate().for_each(|(i, (f, t))| {
        let mut fs = Vec3::zeros();
        let mut ts = Vec3::zeros();
        for &e in &adj[start[i] as usize..start[i + 1] as usize] {
            let k = (e & !B_SIDE) as usize;
            if e & B_SIDE != 0 {
                fs -= force[k];
            } else {
                fs += force[k];
            }
            ts += (radius[i] - cut[k]) * arm[k];
        }
        *f += fs;
        *t += ts;
    });
}

/// Particle–wall forces, added to `f`, `t`. `hist` holds one spring per
/// particle and wall (`i * walls.len() + w`).
pub fn wall_forces<L: ContactLaw>(law: &L, p: &mut Particles, walls: &[Wall], hist: &mut [Vec3], dt: f64, windowed: bool) -> ContactStats {
    let nw = walls.len();
    if nw == 0 {
        return ContactStats::default();
    }
    let (x, v, w, radius, inv_mass, id) = (&p.x, &p.vp, &p.wp, &p.radius, &p.inv_mass, &p.id);
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let stats: Vec<ContactStats> =
        p.f.par_chunks_mut(PAIR_CHUNK)
            .zip(p.t.par_chunks_mut(PAIR_CHUNK))
            .zip(hist.par_chunks_mut(PAIR_CHUNK * nw))
            .enumerate()
            .map(|(c, ((fc, tc), hc))| {
                let mut st = ContactStats::default();
                let i0 = c * PAIR_CHUNK;
                for k in 0..fc.len() {
                    let i = i0 + k;
                    if inv_mass[i] == 0.0 {
                        continue;
                    }
                    for (iw, wall) in walls.iter().enumerate() {
                        let h = &mut hc[k * nw + iw];
                        let r = radius[i];
                        let psi = r - wall.distance(&x[i]);
                        let n = -wall.normal;
                        let arm = if windowed { r } else { r - 0.5 * psi };
                        let v_ab = v[i] + (arm * w[i]).cross(&n);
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
                        let out = law.force(&input, h);
                        fc[k] += frac * out.force;
                        tc[k] += frac * arm * n.cross(&out.f_t);
                        st.contacts += 1;
                        let ratio = delta / r;
                        if ratio > st.max_overlap_ratio {
                            st.max_overlap_ratio = ratio;
                            st.worst = Some((id[i], u64::MAX));
                        }
                    }
                }
                st
            })
            .collect();
    merge_stats(stats)
}
