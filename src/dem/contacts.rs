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
use crate::closures::contact::{tangential_v3, ContactLaw, TangentialRule, Vec3, V3};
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
    /// Sum of the contact forces on the particles, N: the wall pass only
    /// (pair forces cancel in pairs and are not summed). Chunk sums added
    /// in chunk order, so the same whatever the thread count.
    pub force: [f64; 3],
}

const PAIR_CHUNK: usize = 2048;

/// Fraction of the impulse window in contact and the overlap to evaluate the
/// law at, for signed overlap `psi` (m) and approach rate `u` (m/s); `None`
/// when out of contact. Without the window: in contact iff `psi > 0`.
/// The kernels pass `windowed && partial`: without the partial-contact
/// branch (the diagnostic [`crate::dem::Dem::partial_window`]) the window's
/// other two branches agree with this test, so the contact is the unwindowed
/// one.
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

/// Runs `f` in a function of its own, so that profiles (callgrind) show each
/// kernel's cost apart from the rayon plumbing around it.
#[inline(never)]
pub(crate) fn out_of_line<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// The velocities the contact damping sees (see [`super::integrate`]):
/// with `predict`, `v + dt/2 F/m` and `w + dt/2 T/I` from the half-step
/// velocities and the last forces (what the first half kick added, so the
/// same bits as a stored prediction), else the velocities themselves.
#[derive(Clone, Copy)]
struct Predicted<'a> {
    v: &'a [Vec3],
    w: &'a [Vec3],
    f: &'a [Vec3],
    t: &'a [Vec3],
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
    h: f64,
    predict: bool,
}

impl<'a> Predicted<'a> {
    fn new(p: &'a Particles, dt: f64, predict: bool) -> Self {
        let n = p.len();
        Predicted {
            v: &p.v[..n],
            w: &p.w[..n],
            f: &p.f[..n],
            t: &p.t[..n],
            inv_mass: &p.inv_mass[..n],
            inv_inertia: &p.inv_inertia[..n],
            h: 0.5 * dt,
            predict,
        }
    }

    /// Velocity and angular velocity of particle `i`.
    ///
    /// # Safety
    /// `i` below the particle count.
    #[inline(always)]
    unsafe fn at(&self, i: usize) -> (V3, V3) {
        let (v, w) = (ld(self.v, i), ld(self.w, i));
        if self.predict {
            (
                v + (self.h * at(self.inv_mass, i)) * ld(self.f, i),
                w + (self.h * at(self.inv_inertia, i)) * ld(self.t, i),
            )
        } else {
            (v, w)
        }
    }
}

/// `v[i]` as a [`V3`], without a bounds check.
///
/// # Safety
/// `i < v.len()`.
#[inline(always)]
unsafe fn ld(v: &[Vec3], i: usize) -> V3 {
    debug_assert!(i < v.len());
    V3::from(v.get_unchecked(i))
}

/// `v[i]` without a bounds check.
///
/// # Safety
/// `i < v.len()`.
#[inline(always)]
pub(crate) unsafe fn at<T: Copy>(v: &[T], i: usize) -> T {
    debug_assert!(i < v.len());
    *v.get_unchecked(i)
}

/// Compute every pair's force into the list (and update its spring).
///
/// `reach` (m) bounds how far apart two particles may be and still touch
/// inside the impulse window: twice the largest speed times `dt/2`.
///
/// Pairs farther apart than `R_a + R_b + reach` (most of the list) cost one
/// squared distance: they write nothing unless they touched last step (then
/// their spring is cleared). A touching pair takes one square root and one
/// reciprocal for its normal, one division for its effective mass, and the
/// law's coefficients (the linear law: one square root); the Coulomb test
/// compares squares.
#[allow(clippy::too_many_arguments)]
pub fn pair_forces<L: ContactLaw>(
    law: &L,
    p: &Particles,
    list: &mut PairList,
    dt: f64,
    windowed: bool,
    partial: bool,
    predict: bool,
    reach: f64,
) -> ContactStats {
    let n = p.len();
    // The kernel reads particles at the list's indices unchecked: they are
    // valid for the particles the list was built for.
    assert!(!list.stale && list.x_ref.len() == n, "pair_forces: the pair list is stale");
    let (a, b) = (&list.a, &list.b);
    assert!(a.len() == list.out.len() && b.len() == a.len() && list.hist.len() == a.len() && list.touching.len() == a.len());
    // `classic` is LIGGGHTS's scheme throughout: its tangential rule and its
    // lever arm R - delta/2.
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let mu = law.friction();
    let (x, radius, inv_mass, id) = (&p.x[..n], &p.radius[..n], &p.inv_mass[..n], &p.id[..n]);
    let vel = Predicted::new(p, dt, predict);
    let stats: Vec<ContactStats> = list
        .out
        .par_chunks_mut(PAIR_CHUNK)
        .zip(list.hist.par_chunks_mut(PAIR_CHUNK))
        .zip(list.touching.par_chunks_mut(PAIR_CHUNK))
        .enumerate()
        .map(|(c, ((out, hist), touching))| {
            out_of_line(|| {
                let mut st = ContactStats::default();
                let k0 = c * PAIR_CHUNK;
                let (a, b) = (&a[k0..k0 + out.len()], &b[k0..k0 + out.len()]);
                for k in 0..out.len() {
                    let ia = a[k] as usize;
                    let ib = b[k] as usize;
                    // SAFETY: `build` made `a`, `b` indices below `n` (asserted
                    // above: the list was built for these particles).
                    let (xa, xb, ra, rb) = unsafe { (ld(x, ia), ld(x, ib), at(radius, ia), at(radius, ib)) };
                    let d = xb - xa;
                    let sum = ra + rb;
                    let dist2 = d.x * d.x + d.y * d.y + d.z * d.z;
                    let touch = sum + reach;
                    if dist2 >= touch * touch {
                        if touching[k] != 0 {
                            touching[k] = 0;
                            hist[k] = Vec3::zeros();
                        }
                        continue;
                    }
                    let dist = dist2.sqrt();
                    let nrm = d / dist;
                    let psi = sum - dist;
                    let h = if windowed { 0.0 } else { 0.5 * psi };
                    // SAFETY: as above.
                    let ((vpa, wpa), (vpb, wpb)) = unsafe { (vel.at(ia), vel.at(ib)) };
                    let v_ab = vpa - vpb + ((ra - h) * wpa + (rb - h) * wpb).cross(nrm);
                    let u = v_ab.dot(nrm);
                    let Some((frac, delta)) = window(psi, u, dt, windowed && partial) else {
                        if touching[k] != 0 {
                            touching[k] = 0;
                            hist[k] = Vec3::zeros();
                        }
                        continue;
                    };
                    // SAFETY: as above.
                    let (ima, imb) = unsafe { (at(inv_mass, ia), at(inv_mass, ib)) };
                    let co = law.coefficients(delta, ra * rb / sum, 1.0 / (ima + imb));
                    let v_n = nrm * u;
                    let v_t = v_ab - v_n;
                    let f_n = -co.k_n * delta * nrm - co.eta_n * v_n;
                    let mut spring = V3::from(&hist[k]);
                    let f_t = tangential_v3(co.k_t, co.eta_t, mu, f_n.norm2(), nrm, v_t, dt * frac, rule, &mut spring);
                    hist[k] = spring.into();
                    out[k] = PairOut {
                        force: frac * (f_n + f_t),
                        arm: frac * nrm.cross(f_t),
                        arm_cut: h,
                    };
                    touching[k] = 1;
                    st.contacts += 1;
                    let r_min = ra.min(rb);
                    if delta > st.max_overlap_ratio * r_min {
                        st.max_overlap_ratio = delta / r_min;
                        // SAFETY: as above.
                        st.worst = Some(unsafe { (at(id, ia), at(id, ib)) });
                    }
                }
                st
            })
        })
        .collect();
    merge_stats(stats)
}

fn merge_stats(stats: Vec<ContactStats>) -> ContactStats {
    let mut total = ContactStats::default();
    for s in stats {
        total.contacts += s.contacts;
        for d in 0..3 {
            total.force[d] += s.force[d];
        }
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
    partial: bool,
    predict: bool,
    kick: bool,
) -> ContactStats {
    let nw = walls.len();
    let n = p.len();
    assert!(list.start.len() == n + 1, "particle_forces: the pair list is stale");
    let (outs, touching, start, adj) = (&list.out[..], &list.touching[..], &list.start, &list.adj);
    assert!(touching.len() == outs.len() && adj.len() == 2 * outs.len());
    let gravity = V3::from(&body.gravity);
    let (x, radius, mass, inv_mass, inv_inertia, id) = (&p.x, &p.radius, &p.mass, &p.inv_mass, &p.inv_inertia, &p.id);
    let h_dt = 0.5 * dt;
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let mu = law.friction();
    // How far from a wall the impulse window can still reach: the largest
    // speed times dt/2.
    let wall_reach = if windowed { 0.5 * body.max_speed * dt } else { 0.0 };
    // The walls marked near each particle at the last build, while the
    // window does not reach past what the marks allow for; otherwise all.
    let near = list.near_walls().filter(|m| m.len() == n && wall_reach <= 0.5 * list.skin);
    let all_walls: u64 = if nw >= 64 { u64::MAX } else { (1u64 << nw) - 1 };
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
                out_of_line(|| {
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
                        let mut f = mass[i] * gravity;
                        if !body.external.is_empty() {
                            f += V3::from(&body.external[i]);
                        }
                        let mut t = V3::ZERO;
                        for &e in &adj[start[i] as usize..start[i + 1] as usize] {
                            let kp = (e & !B_SIDE) as usize;
                            // SAFETY: `build` made every `adj` entry (less
                            // `B_SIDE`) a pair index below `npairs`, the
                            // length of `out` and `touching` (asserted above).
                            if unsafe { at(touching, kp) } == 0 {
                                continue;
                            }
                            // SAFETY: as above.
                            let o = unsafe { outs.get_unchecked(kp) };
                            if e & B_SIDE != 0 {
                                f -= o.force;
                            } else {
                                f += o.force;
                            }
                            t += (r - o.arm_cut) * o.arm;
                        }
                        let mut mask = match near {
                            Some(m) => m[i],
                            None => all_walls,
                        };
                        let xi = V3::from(&x[i]);
                        // The velocities the damping sees (as `Predicted`;
                        // `fc`, `tc` still hold the last forces here).
                        let (vpi, wpi) = if predict {
                            (
                                V3::from(&vc[k]) + (h_dt * inv_mass[i]) * V3::from(&fc[k]),
                                V3::from(&wc[k]) + (h_dt * inv_inertia[i]) * V3::from(&tc[k]),
                            )
                        } else {
                            (V3::from(&vc[k]), V3::from(&wc[k]))
                        };
                        while mask != 0 {
                            let iw = mask.trailing_zeros() as usize;
                            mask &= mask - 1;
                            if iw >= nw {
                                break;
                            }
                            let wall = &walls[iw];
                            let h = &mut hc[k * stride + iw];
                            let psi = r - (xi - V3::from(&wall.point)).dot(V3::from(&wall.normal));
                            // Beyond what the impulse window can reach: no contact.
                            if psi < -wall_reach {
                                *h = Vec3::zeros();
                                continue;
                            }
                            let n = -V3::from(&wall.normal);
                            let arm = if windowed { r } else { r - 0.5 * psi };
                            let v_ab = vpi + (arm * wpi).cross(n);
                            let u = v_ab.dot(n);
                            let contact = if wall.covers(&x[i]) {
                                window(psi, u, dt, windowed && partial)
                            } else {
                                None
                            };
                            let Some((frac, delta)) = contact else {
                                *h = Vec3::zeros();
                                continue;
                            };
                            let co = law.coefficients(delta, r, 1.0 / inv_mass[i]);
                            let v_n = n * u;
                            let v_t = v_ab - v_n;
                            let f_n = -co.k_n * delta * n - co.eta_n * v_n;
                            let mut spring = V3::from(&*h);
                            let f_t = tangential_v3(co.k_t, co.eta_t, mu, f_n.norm2(), n, v_t, dt * frac, rule, &mut spring);
                            *h = spring.into();
                            let fw = frac * (f_n + f_t);
                            f += fw;
                            t += frac * arm * n.cross(f_t);
                            st.contacts += 1;
                            st.force[0] += fw.x;
                            st.force[1] += fw.y;
                            st.force[2] += fw.z;
                            if delta > st.max_overlap_ratio * r {
                                st.max_overlap_ratio = delta / r;
                                st.worst = Some((id[i], u64::MAX));
                            }
                        }
                        let (f, t) = (Vec3::from(f), Vec3::from(t));
                        fc[k] = f;
                        tc[k] = t;
                        if kick {
                            kick_one(&mut vc[k], &mut wc[k], &f, &t, inv_mass[i], inv_inertia[i], dt);
                        }
                    }
                    st
                })
            })
            .collect();
    merge_stats(stats)
}
