//! The contact stage: pair forces over the Verlet list, wall forces, and the
//! gather of pair forces onto particles.
//!
//! Dispatch on the contact law happens once per stage (`match` in
//! [`super::Dem`]); the kernels here are generic over [`ContactLaw`].

use super::neighbor::{PairList, B_SIDE};
use super::particles::Particles;
use super::walls::Wall;
use crate::closures::contact::{ContactInput, ContactLaw, Vec3};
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

/// Compute every pair's force into the list (and update its spring).
pub fn pair_forces<L: ContactLaw>(law: &L, p: &Particles, list: &mut PairList, dt: f64) -> ContactStats {
    let (a, b) = (&list.a, &list.b);
    let stats: Vec<ContactStats> = list
        .force
        .par_chunks_mut(PAIR_CHUNK)
        .zip(list.torque_arm.par_chunks_mut(PAIR_CHUNK))
        .zip(list.hist.par_chunks_mut(PAIR_CHUNK))
        .enumerate()
        .map(|(c, ((force, arm), hist))| {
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
                if dist2 >= sum * sum {
                    force[k] = Vec3::zeros();
                    arm[k] = Vec3::zeros();
                    hist[k] = Vec3::zeros();
                    continue;
                }
                let dist = dist2.sqrt();
                let n = d / dist;
                let delta = sum - dist;
                let v_ab = p.v[ia] - p.v[ib] + (ra * p.w[ia] + rb * p.w[ib]).cross(&n);
                let v_n = n * v_ab.dot(&n);
                let input = ContactInput {
                    delta,
                    n,
                    v_n,
                    v_t: v_ab - v_n,
                    m_eff: 1.0 / (p.inv_mass[ia] + p.inv_mass[ib]),
                    r_eff: ra * rb / sum,
                    dt,
                };
                let out = law.force(&input, &mut hist[k]);
                force[k] = out.force;
                arm[k] = n.cross(&out.f_t);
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
    let (force, arm, start, adj) = (&list.force, &list.torque_arm, &list.start, &list.adj);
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
            ts += arm[k];
        }
        *f += fs;
        *t += radius[i] * ts;
    });
}

/// Particle–wall forces, added to `f`, `t`. `hist` holds one spring per
/// particle and wall (`i * walls.len() + w`).
pub fn wall_forces<L: ContactLaw>(law: &L, p: &mut Particles, walls: &[Wall], hist: &mut [Vec3], dt: f64) -> ContactStats {
    let nw = walls.len();
    if nw == 0 {
        return ContactStats::default();
    }
    let (x, v, w, radius, inv_mass, id) = (&p.x, &p.v, &p.w, &p.radius, &p.inv_mass, &p.id);
    let stats: Vec<ContactStats> = p
        .f
        .par_chunks_mut(PAIR_CHUNK)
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
                    let dist = wall.distance(&x[i]);
                    if dist >= r || !wall.covers(&x[i]) {
                        *h = Vec3::zeros();
                        continue;
                    }
                    let n = -wall.normal;
                    let delta = r - dist;
                    let v_ab = v[i] + (r * w[i]).cross(&n);
                    let v_n = n * v_ab.dot(&n);
                    let input = ContactInput { delta, n, v_n, v_t: v_ab - v_n, m_eff: 1.0 / inv_mass[i], r_eff: r, dt };
                    let out = law.force(&input, h);
                    fc[k] += out.force;
                    tc[k] += r * n.cross(&out.f_t);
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
