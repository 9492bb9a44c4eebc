//! Time integration: velocity Verlet for translation and rotation (second
//! order, time-reversible for conservative forces).
//!
//! One step of length `dt`:
//! ```text
//! v(t+dt/2) = v(t) + dt/2 F(t)/m           w(t+dt/2) = w(t) + dt/2 T(t)/I      (kick)
//! x(t+dt)   = x(t) + dt v(t+dt/2)                                              (drift)
//! F(t+dt), T(t+dt) from x(t+dt) and a velocity at t+dt (below)
//! v(t+dt)   = v(t+dt/2) + dt/2 F(t+dt)/m   w(t+dt) = w(t+dt/2) + dt/2 T(t+dt)/I (kick)
//! ```
//! The contact damping needs a velocity at `t+dt`, which velocity Verlet does
//! not have yet. Two choices, a case setting (`particles.contact_integration`):
//! - `windowed` (default): the predicted velocity `v(t+dt/2) + dt/2 F(t)/m`
//!   (second order), and contacts that begin or end inside a step's impulse
//!   window act for the fraction of the window they last (see
//!   [`super::contacts`]). This removes the O(dt) error in the restitution
//!   that comes from where a contact starts relative to the step grid.
//! - `classic`: the half-step velocity `v(t+dt/2)` and no window, which is
//!   exactly what LIGGGHTS's `fix nve/sphere` with `hooke/stiffness` does,
//!   together with LIGGGHTS's tangential rule
//!   ([`crate::closures::contact::TangentialRule::Liggghts`]) and lever arm
//!   `R - delta/2`; kept so that cfddem and LIGGGHTS can be compared step for
//!   step (head-on and wall collisions agree to 1e-14).
//!
//! `I = (2/5) m R^2`; frozen particles (`inv_mass = 0`) do not move.
//!
//! ## Implicit drag ([`drag_kick`])
//! With the coupling's `particle_drag = "semi_implicit"` the drag
//! `K (u - v)` (`u` the gas velocity at the particle, held over the gas
//! step) is not in the force `F`: each half kick of length `h` integrates
//! `dv/dt = (u - v) K/m + F/m` exactly with `F` held over the half kick,
//! ```text
//! v' = v + c1 (u - v) + c2 F/m,    c1 = 1 - exp(-h K/m),   c2 = c1 m/K   (-> h as K -> 0)
//! ```
//! (exponential Euler: L-stable, so any `h K/m` relaxes without overshoot,
//! exact for a constant `F`, so the terminal slip `F/K` is exact, and
//! `h F/m + h (K/m)(u - v) + O(h^2)` for small `h K/m`, i.e. consistent with
//! the explicit kick). The first half kick is applied as the effective force
//! `(v' - v) m/h` in place of `F` (so the contact pass's velocity prediction
//! sees it too); the second is redone after the force pass: the velocity
//! before it is recovered as `v - h F/m` (round-off only). Each kick adds its
//! drag impulse `m (v' - v) - h F` to [`super::ImplicitDrag::impulse`].

use super::particles::Particles;
use crate::closures::contact::{Vec3, V3};
use rayon::prelude::*;

/// What the drift pass measures on the way.
#[derive(Debug, Clone, Copy, Default)]
pub struct DriftInfo {
    /// Largest squared displacement since the neighbour list was built, m^2
    /// (infinite when the reference positions do not match).
    pub max_disp2: f64,
    /// Largest predicted speed, m/s.
    pub max_speed: f64,
}

/// First half kick and drift. The contact pass predicts the velocities
/// from the half-step ones and the forces (`predict`: full-step prediction
/// `v + dt/2 F/m`; otherwise the half-step velocity), so none are stored; this
/// pass measures the largest predicted speed and the largest displacement
/// from `x_ref` on the way (max reductions are exact, so the result is
/// thread-independent).
pub fn kick_drift(p: &mut Particles, dt: f64, predict: bool, x_ref: &[Vec3]) -> DriftInfo {
    const CHUNK: usize = 2048;
    let h = 0.5 * dt;
    let have_ref = x_ref.len() == p.x.len();
    let (f, t, im, ii) = (&p.f, &p.t, &p.inv_mass, &p.inv_inertia);
    let (d2, sp) =
        p.x.par_chunks_mut(CHUNK)
            .zip(p.v.par_chunks_mut(CHUNK))
            .zip(p.w.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((xc, vc), wc))| {
                let i0 = c * CHUNK;
                let m = xc.len();
                let (f, t, im, ii) = (&f[i0..i0 + m], &t[i0..i0 + m], &im[i0..i0 + m], &ii[i0..i0 + m]);
                let (vc, wc) = (&mut vc[..m], &mut wc[..m]);
                let (mut d2, mut sp) = (0.0f64, 0.0f64);
                for k in 0..m {
                    if im[k] == 0.0 {
                        continue;
                    }
                    let dv = (h * im[k]) * V3::from(&f[k]);
                    let dw = (h * ii[k]) * V3::from(&t[k]);
                    let v = V3::from(&vc[k]) + dv;
                    let w = V3::from(&wc[k]) + dw;
                    let x = V3::from(&xc[k]) + dt * v;
                    // The prediction the contact pass makes (`dv` once more).
                    let vp = if predict { v + dv } else { v };
                    vc[k] = v.into();
                    wc[k] = w.into();
                    xc[k] = x.into();
                    let dk = if have_ref {
                        (x - V3::from(&x_ref[i0 + k])).norm2()
                    } else {
                        f64::INFINITY
                    };
                    d2 = d2.max(dk);
                    sp = sp.max(vp.norm2());
                }
                (d2, sp)
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    DriftInfo {
        max_disp2: d2,
        max_speed: sp.sqrt(),
    }
}

/// Which half kick [`drag_kick`] does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DragKick {
    /// Before `kick_drift`: replace `F` by the effective force.
    First,
    /// After the force pass (which kicked with `F` alone): redo the kick with the drag.
    Second,
}

/// A half kick with the implicit drag (see the module docs).
pub fn drag_kick(p: &mut Particles, drag: &mut [super::ImplicitDrag], dt: f64, which: DragKick) {
    let h = 0.5 * dt;
    let (im, m) = (&p.inv_mass, &p.mass);
    p.f.par_iter_mut()
        .zip(p.v.par_iter_mut())
        .zip(drag.par_iter_mut())
        .enumerate()
        .for_each(|(i, ((f, v), d))| {
            if im[i] == 0.0 {
                return;
            }
            let fv = V3::from(&*f);
            let v0 = match which {
                DragKick::First => V3::from(&*v),
                DragKick::Second => V3::from(&*v) - (h * im[i]) * fv,
            };
            let x = h * d.rate;
            let c1 = -(-x).exp_m1();
            let c2 = if d.rate > 0.0 { c1 / d.rate } else { h };
            let dv = c1 * (V3::from(&d.u) - v0) + (c2 * im[i]) * fv;
            let imp = m[i] * dv - h * fv;
            d.impulse = (V3::from(&d.impulse) + imp).into();
            match which {
                DragKick::First => *f = ((m[i] / h) * dv).into(),
                DragKick::Second => *v = (v0 + dv).into(),
            }
        });
}

/// Second half kick of one particle (fused into the force pass, see
/// [`super::contacts::particle_forces`]).
#[inline(always)]
pub fn kick_one(v: &mut Vec3, w: &mut Vec3, f: &Vec3, t: &Vec3, inv_mass: f64, inv_inertia: f64, dt: f64) {
    let h = 0.5 * dt;
    *v += h * inv_mass * f;
    *w += h * inv_inertia * t;
}
