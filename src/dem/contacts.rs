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
//!
//! A stay in the partial band that begins from full contact (a contact
//! opening) keeps the half-width of its first band step for the spring until
//! it leaves the band, and the dashpot keeps the fraction of each step's own
//! rate ([`window`] says why): the spring force of a contact that opens
//! partly and closes again is then conservative. The state lives in the
//! contact's [`History`] beside its tangential spring.

use super::integrate::kick_one;
use super::neighbor::{PairList, PairOut};
use super::particles::Particles;
use super::wall_springs::WallSprings;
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

/// Particles per chunk of the per-particle pass.
const PARTICLE_CHUNK: usize = 2048;

/// What a contact keeps from one step to the next: its tangential spring
/// and the impulse window's state (module docs). The default (all zero) is
/// a pair or wall not in contact.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    /// Tangential spring, m.
    pub spring: Vec3,
    /// The window's band state: [`BAND_FULL`] after a step in full contact,
    /// the frozen half-width (m, > 0) of a stay in the partial band that
    /// began from full contact, 0 otherwise.
    pub band: f64,
}

impl History {
    /// Whether the contact holds anything to carry to the next step.
    #[inline]
    pub fn in_use(&self) -> bool {
        *self != History::default()
    }
}

/// [`History::band`] after a step in full contact.
pub const BAND_FULL: f64 = -1.0;

/// What the impulse window makes of one contact this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Fraction of the window in contact for the spring (and the tangential
    /// force): from the frozen half-width in a frozen stay.
    pub frac: f64,
    /// Overlap to evaluate the law at, m.
    pub delta: f64,
    /// Fraction of the window in contact for the normal dashpot: from this
    /// step's rate always.
    pub damp: f64,
}

impl Window {
    /// The normal dashpot coefficient `eta` (kg/s) to put inside the force
    /// that `frac` scales, so that the dashpot acts with its own fraction
    /// `damp`: `eta` itself (the same bits) unless a frozen stay made the
    /// two fractions differ. The pair and wall kernels and the damping
    /// calibration's replica all take it from here.
    #[inline(always)]
    pub fn dashpot(&self, eta: f64) -> f64 {
        if self.damp == self.frac {
            eta
        } else {
            self.damp / self.frac * eta
        }
    }
}

/// The impulse window of a contact with signed overlap `psi` (m) and
/// approach rate `u` (m/s), updating its band state `band`
/// ([`History::band`]); `None` when out of contact. Without the window: in
/// contact iff `psi > 0`, and `band` is left alone.
/// The kernels pass `windowed && partial`: without the partial-contact
/// branch (the diagnostic [`crate::dem::Dem::partial_window`]) the window's
/// other two branches agree with this test, so the contact is the unwindowed
/// one.
///
/// A stay in the partial band (`|psi| < |u| dt/2`) that begins from full
/// contact keeps the half-width of its first band step for its spring until
/// it leaves the band: the spring force of the stay is then a function of
/// the overlap alone, so a contact that opens partly and closes again does
/// no net work. With the half-width of each step's own rate (the window
/// until 2026-12-21) such contacts pumped energy into an oscillating
/// packing and the step limit fell to 0.331 t_c against the theory's 0.457
/// (`verification/stability/dem_step`). The dashpot takes energy out
/// whatever its fraction, so it keeps the fraction of this step's rate,
/// which is what keeps damped exits exact: freezing it too widened the
/// restitution's spread over start phases at t_c/10 for e_n = 0.5 from
/// 0.22 % to 0.78 % (`window_variants.py` there).
#[inline(always)]
pub fn window(psi: f64, u: f64, dt: f64, windowed: bool, band: &mut f64) -> Option<Window> {
    if !windowed {
        return if psi > 0.0 {
            Some(Window {
                frac: 1.0,
                delta: psi,
                damp: 1.0,
            })
        } else {
            None
        };
    }
    let own = 0.5 * u.abs() * dt;
    let frozen = *band > 0.0;
    let half = if frozen { *band } else { own };
    let hi = psi + half;
    if hi <= 0.0 {
        *band = 0.0;
        None
    } else if psi - half >= 0.0 {
        *band = BAND_FULL;
        Some(Window {
            frac: 1.0,
            delta: psi,
            damp: 1.0,
        })
    } else {
        let frac = hi / (2.0 * half);
        let damp = if !frozen {
            frac
        } else if psi + own <= 0.0 {
            0.0
        } else if psi - own >= 0.0 {
            1.0
        } else {
            (psi + own) / (2.0 * own)
        };
        // Freeze a stay begun from full contact (or keep it frozen).
        *band = if *band != 0.0 { half } else { 0.0 };
        Some(Window {
            frac,
            delta: 0.5 * hi,
            damp,
        })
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

/// `list.out` shared by the chunks of the pair pass.
#[derive(Clone, Copy)]
struct SharedOut(*mut PairOut);

// SAFETY: the chunks write disjoint slots (below).
unsafe impl Send for SharedOut {}
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// Write slot `e` of `out`.
    ///
    /// # Safety
    /// `e` is the `b_slot` of a pair of the calling chunk's rows: `build`
    /// made `b_slot` a permutation of `0..npairs` (`npairs = out.len()`),
    /// so `e` is in bounds and no other chunk writes it, and nothing reads
    /// `out` during the pair pass.
    #[inline(always)]
    unsafe fn write(self, e: u32, v: PairOut) {
        *self.0.add(e as usize) = v;
    }
}

/// A pair in contact last step and not now: its spring and what side b got
/// go back to zero (once; the gather then adds the zeros).
///
/// # Safety
/// As [`SharedOut::write`] for `slot`.
#[inline(always)]
unsafe fn end_contact(touching: &mut u8, hist: &mut History, out: SharedOut, slot: u32) {
    if *touching != 0 {
        *touching = 0;
        *hist = History::default();
        out.write(slot, PairOut::default());
    }
}

/// Particles per chunk of the pair pass (a chunk takes their rows of pairs).
const ROW_CHUNK: usize = 512;

/// How many pairs ahead the pair pass prefetches side b's slot in `out`.
///
/// Those slots are laid out by side b, so the row-wise pass writes them
/// scattered over an array of 48 B per pair (4.5 MB for the 93,329 listed
/// pairs of `dense_20k`, larger than the L2 cache), and those writes, not
/// the arithmetic, bound the pass: versions that took the touching pairs
/// eight at a time in AVX-512 lanes (the same bits) ran at 0.88-1.04 times
/// this scalar pass, while this prefetch alone gave 1.10-1.14 (three
/// simultaneous pairs, one thread). 16 ahead measured the same as 8.
const PREFETCH: usize = 8;

/// Compute every pair's force (and update its spring), row by row: side a's
/// forces and torques are summed into `list.a_force`, `list.a_torque`, and
/// what side b gets is written to its slot in `list.out`.
///
/// `reach` (m) bounds how far apart two particles may be and still touch
/// inside the impulse window: twice the largest speed times `dt/2`.
///
/// Pairs farther apart than `R_a + R_b + reach` (most of the list) cost one
/// squared distance: they write nothing unless they touched last step (then
/// their spring and `out` are cleared). A touching pair takes one square
/// root and one reciprocal for its normal, one division for its effective
/// mass, and the law's coefficients (the linear law: one square root); the
/// Coulomb test compares squares.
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
    let npairs = list.a.len();
    assert!(list.b.len() == npairs && list.out.len() == npairs && list.hist.len() == npairs && list.touching.len() == npairs);
    assert!(list.a_start.len() == n + 1 && list.a_start[n] as usize == npairs && list.a_force.len() == n && list.a_torque.len() == n);
    assert!(list.b_slot.len() == npairs);
    // `classic` is LIGGGHTS's scheme throughout: its tangential rule and its
    // lever arm R - delta/2.
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let mu = law.friction();
    let (x, radius, inv_mass, id) = (&p.x[..n], &p.radius[..n], &p.inv_mass[..n], &p.id[..n]);
    let vel = Predicted::new(p, dt, predict);
    let (b_idx, a_start) = (&list.b[..], &list.a_start[..]);
    // What side b gets goes to its slot in `out`, which chunks of rows share:
    // each pair's slot is its own, so the writes never meet.
    let out = SharedOut(list.out.as_mut_ptr());
    let b_slot = &list.b_slot[..];
    // The rows of each chunk of particles, split off the per-pair arrays.
    let mut chunks = Vec::with_capacity(n.div_ceil(ROW_CHUNK));
    {
        let (mut hist, mut touching) = (&mut list.hist[..], &mut list.touching[..]);
        let (mut fa, mut ta) = (&mut list.a_force[..], &mut list.a_torque[..]);
        for c in 0..n.div_ceil(ROW_CHUNK) {
            let (i0, i1) = (c * ROW_CHUNK, ((c + 1) * ROW_CHUNK).min(n));
            let len = (a_start[i1] - a_start[i0]) as usize;
            let (h, h_rest) = std::mem::take(&mut hist).split_at_mut(len);
            let (t, t_rest) = std::mem::take(&mut touching).split_at_mut(len);
            let (f1, f_rest) = std::mem::take(&mut fa).split_at_mut(i1 - i0);
            let (t1, t1_rest) = std::mem::take(&mut ta).split_at_mut(i1 - i0);
            (hist, touching, fa, ta) = (h_rest, t_rest, f_rest, t1_rest);
            chunks.push((i0, h, t, f1, t1));
        }
    }
    let stats: Vec<ContactStats> = chunks
        .into_par_iter()
        .map(|(i0, hist, touching, fa, ta)| {
            out_of_line(|| {
                let mut st = ContactStats::default();
                let k0 = a_start[i0] as usize;
                for (r, (fa, ta)) in fa.iter_mut().zip(ta.iter_mut()).enumerate() {
                    let ia = i0 + r;
                    let (ks, ke) = (a_start[ia] as usize - k0, a_start[ia + 1] as usize - k0);
                    // A particle with no pairs as side a writes nothing
                    // (the gather does not read it): dilute scenes stream
                    // no sums for most particles.
                    if ks == ke {
                        continue;
                    }
                    let mut f_a = V3::ZERO;
                    let mut t_a = V3::ZERO;
                    // SAFETY: `ia < n`.
                    let (xa, ra, ima) = unsafe { (ld(x, ia), at(radius, ia), at(inv_mass, ia)) };
                    // SAFETY: as above.
                    let (vpa, wpa) = unsafe { vel.at(ia) };
                    for k in ks..ke {
                        // SAFETY: `k0 + k < npairs`, and `build` made `b`
                        // indices below `n` (asserted above: the list was
                        // built for these particles).
                        let ib = unsafe { at(b_idx, k0 + k) } as usize;
                        #[cfg(target_arch = "x86_64")]
                        if k0 + k + PREFETCH < npairs {
                            // SAFETY: the pair index is tested above, and `b_slot`
                            // entries are below `npairs` (see `SharedOut::write`), so the
                            // address lies in `out`; a prefetch changes no memory.
                            unsafe {
                                let e = at(b_slot, k0 + k + PREFETCH) as usize;
                                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(out.0.add(e) as *const i8);
                            }
                        }
                        let (xb, rb) = unsafe { (ld(x, ib), at(radius, ib)) };
                        let d = xb - xa;
                        let sum = ra + rb;
                        let dist2 = d.x * d.x + d.y * d.y + d.z * d.z;
                        let touch = sum + reach;
                        if dist2 >= touch * touch {
                            // SAFETY: see `SharedOut::write`.
                            unsafe { end_contact(&mut touching[k], &mut hist[k], out, at(b_slot, k0 + k)) };
                            continue;
                        }
                        let dist = dist2.sqrt();
                        let nrm = d / dist;
                        let psi = sum - dist;
                        let h = if windowed { 0.0 } else { 0.5 * psi };
                        // SAFETY: as above.
                        let (vpb, wpb) = unsafe { vel.at(ib) };
                        let v_ab = vpa - vpb + ((ra - h) * wpa + (rb - h) * wpb).cross(nrm);
                        let u = v_ab.dot(nrm);
                        let Some(win) = window(psi, u, dt, windowed && partial, &mut hist[k].band) else {
                            // SAFETY: see `SharedOut::write`.
                            unsafe { end_contact(&mut touching[k], &mut hist[k], out, at(b_slot, k0 + k)) };
                            continue;
                        };
                        let (frac, delta) = (win.frac, win.delta);
                        // SAFETY: as above.
                        let imb = unsafe { at(inv_mass, ib) };
                        let co = law.coefficients(delta, ra * rb / sum, 1.0 / (ima + imb));
                        let v_n = nrm * u;
                        let v_t = v_ab - v_n;
                        let f_n = -co.k_n * delta * nrm - win.dashpot(co.eta_n) * v_n;
                        let mut spring = V3::from(&hist[k].spring);
                        let f_t = tangential_v3(co.k_t, co.eta_t, mu, f_n.norm2(), nrm, v_t, dt * frac, rule, &mut spring);
                        hist[k].spring = spring.into();
                        let force = frac * (f_n + f_t);
                        let arm = frac * nrm.cross(f_t);
                        f_a += force;
                        t_a += (ra - h) * arm;
                        // SAFETY: see `SharedOut::write`.
                        unsafe {
                            out.write(
                                at(b_slot, k0 + k),
                                PairOut {
                                    force,
                                    torque_b: (rb - h) * arm,
                                },
                            )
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
                    (*fa, *ta) = (f_a, t_a);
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
/// (side b's in partner-id order from `out`, then side a's sums from the
/// pair pass), particle–wall contacts, and, with `kick`, the
/// second half kick, all in one pass over the particles. `wall_springs`
/// holds the springs of the walls each particle may touch (its layout
/// allowing for the window's reach, see [`super::wall_springs`]). Returns
/// the wall contact statistics.
#[allow(clippy::too_many_arguments)]
pub fn particle_forces<L: ContactLaw>(
    law: &L,
    p: &mut Particles,
    list: &PairList,
    walls: &[Wall],
    wall_springs: &mut WallSprings,
    body: BodyForces,
    dt: f64,
    windowed: bool,
    partial: bool,
    predict: bool,
    kick: bool,
) -> ContactStats {
    let n = p.len();
    assert!(
        list.b_start.len() == n + 1 && list.a_force.len() == n,
        "particle_forces: the pair list is stale"
    );
    assert!(wall_springs.fits(n), "particle_forces: the wall springs' layout is stale");
    let (outs, b_start) = (&list.out[..], &list.b_start);
    let (a_force, a_torque, a_start) = (&list.a_force[..n], &list.a_torque[..n], &list.a_start[..n + 1]);
    assert!(b_start[n] as usize == outs.len());
    let gravity = V3::from(&body.gravity);
    let (x, radius, mass, inv_mass, inv_inertia, id) = (&p.x, &p.radius, &p.mass, &p.inv_mass, &p.inv_inertia, &p.id);
    let h_dt = 0.5 * dt;
    let rule = if windowed { TangentialRule::Spec } else { TangentialRule::Liggghts };
    let mu = law.friction();
    // How far from a wall the impulse window can still reach: the largest
    // speed times dt/2.
    let wall_reach = if windowed { 0.5 * body.max_speed * dt } else { 0.0 };
    // A window reaching past what the layout allows for remakes it here.
    wall_springs.ensure_reach(p, walls, list.skin, wall_reach);
    let (slot_start, slot_wall, spring_chunks) = wall_springs.chunks_mut(PARTICLE_CHUNK);
    let slot_start = &slot_start[..n + 1];
    let stats: Vec<ContactStats> =
        p.f.par_chunks_mut(PARTICLE_CHUNK)
            .zip(p.t.par_chunks_mut(PARTICLE_CHUNK))
            .zip(p.v.par_chunks_mut(PARTICLE_CHUNK).zip(p.w.par_chunks_mut(PARTICLE_CHUNK)))
            .zip(spring_chunks.into_par_iter())
            .enumerate()
            .map(|(c, (((fc, tc), (vc, wc)), hc))| {
                out_of_line(|| {
                    let mut st = ContactStats::default();
                    let i0 = c * PARTICLE_CHUNK;
                    let s0 = slot_start[i0] as usize;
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
                        // Side b's share of its pairs (zero for those not
                        // in contact), in partner-id order, then side a's
                        // sums from the pair pass (where it has pairs as a).
                        for o in &outs[b_start[i] as usize..b_start[i + 1] as usize] {
                            f -= o.force;
                            t += o.torque_b;
                        }
                        if a_start[i + 1] > a_start[i] {
                            f += a_force[i];
                            t += a_torque[i];
                        }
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
                        // The walls it may touch, in increasing index.
                        for s in slot_start[i] as usize..slot_start[i + 1] as usize {
                            let wall = &walls[slot_wall[s] as usize];
                            let h = &mut hc[s - s0];
                            let psi = r - (xi - V3::from(&wall.point)).dot(V3::from(&wall.normal));
                            // Beyond what the impulse window can reach: no contact.
                            if psi < -wall_reach {
                                *h = History::default();
                                continue;
                            }
                            let n = -V3::from(&wall.normal);
                            let arm = if windowed { r } else { r - 0.5 * psi };
                            let v_ab = vpi + (arm * wpi).cross(n);
                            let u = v_ab.dot(n);
                            let contact = if wall.covers(&x[i]) {
                                window(psi, u, dt, windowed && partial, &mut h.band)
                            } else {
                                None
                            };
                            let Some(win) = contact else {
                                *h = History::default();
                                continue;
                            };
                            let (frac, delta) = (win.frac, win.delta);
                            let co = law.coefficients(delta, r, 1.0 / inv_mass[i]);
                            let v_n = n * u;
                            let v_t = v_ab - v_n;
                            let f_n = -co.k_n * delta * n - win.dashpot(co.eta_n) * v_n;
                            let mut spring = V3::from(&h.spring);
                            let f_t = tangential_v3(co.k_t, co.eta_t, mu, f_n.norm2(), n, v_t, dt * frac, rule, &mut spring);
                            h.spring = spring.into();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_freezes_the_springs_half_width_in_a_stay_begun_from_full_contact() {
        let dt = 1e-5;
        // A stay entered from outside is not frozen: each step its own rate.
        let mut band = 0.0;
        let w = window(-0.2e-5, 1.0, dt, true, &mut band).unwrap();
        assert_eq!(band, 0.0);
        assert!(
            (w.frac - 0.3).abs() < 1e-12 && (w.delta - 0.15e-5).abs() < 1e-18 && w.damp == w.frac,
            "{w:?}"
        );
        // Full contact, then the band: the first band step's half-width
        // (0.5e-5 at 1 m/s) is kept for the spring of the next, whatever
        // its rate; the dashpot takes the fraction of the step's own rate.
        assert_eq!(
            window(1e-5, 1.0, dt, true, &mut band),
            Some(Window {
                frac: 1.0,
                delta: 1e-5,
                damp: 1.0
            })
        );
        assert_eq!(band, BAND_FULL);
        let first = window(0.2e-5, -1.0, dt, true, &mut band).unwrap();
        assert_eq!(band, 0.5e-5);
        assert!((first.frac - 0.7).abs() < 1e-12 && first.damp == first.frac, "{first:?}");
        let second = window(-0.1e-5, -0.5, dt, true, &mut band).unwrap();
        assert_eq!(band, 0.5e-5);
        assert!((second.frac - 0.4).abs() < 1e-12, "{second:?}");
        assert!((second.delta - 0.2e-5).abs() < 1e-18, "{second:?}");
        // Own half-width 0.25e-5: (psi + 0.25e-5) / 0.5e-5.
        assert!((second.damp - 0.3).abs() < 1e-12, "{second:?}");
        // The same overlap at another rate: the same spring (conservative).
        let mut b2 = 0.5e-5;
        let other = window(-0.1e-5, -2.0, dt, true, &mut b2).unwrap();
        assert_eq!((other.frac, other.delta), (second.frac, second.delta));
        // Leaving the band resets the state.
        assert_eq!(window(-0.6e-5, -0.5, dt, true, &mut band), None);
        assert_eq!(band, 0.0);
        // Without the window the state is left alone.
        let mut b3 = 0.5e-5;
        assert_eq!(
            window(1e-6, 1.0, dt, false, &mut b3),
            Some(Window {
                frac: 1.0,
                delta: 1e-6,
                damp: 1.0
            })
        );
        assert_eq!(window(-1e-6, 1.0, dt, false, &mut b3), None);
        assert_eq!(b3, 0.5e-5);
        assert!(
            History {
                spring: Vec3::zeros(),
                band: BAND_FULL
            }
            .in_use()
                && !History::default().in_use()
        );
    }
}
