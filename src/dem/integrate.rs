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

use super::particles::Particles;
use rayon::prelude::*;

/// First half kick and drift; fills the predicted velocities `vp`, `wp`
/// (`predict`: full-step prediction; otherwise the half-step velocity).
pub fn kick_drift(p: &mut Particles, dt: f64, predict: bool) {
    let h = 0.5 * dt;
    let (f, t, im, ii) = (&p.f, &p.t, &p.inv_mass, &p.inv_inertia);
    p.x.par_iter_mut()
        .zip(p.v.par_iter_mut())
        .zip(p.w.par_iter_mut())
        .zip(p.vp.par_iter_mut().zip(p.wp.par_iter_mut()))
        .enumerate()
        .for_each(|(i, (((x, v), w), (vp, wp)))| {
            if im[i] == 0.0 {
                return;
            }
            let dv = h * im[i] * f[i];
            let dw = h * ii[i] * t[i];
            *v += dv;
            *w += dw;
            *x += dt * *v;
            if predict {
                *vp = *v + dv;
                *wp = *w + dw;
            } else {
                *vp = *v;
                *wp = *w;
            }
        });
}

/// Second half kick.
pub fn kick(p: &mut Particles, dt: f64) {
    let h = 0.5 * dt;
    let (f, t, im, ii) = (&p.f, &p.t, &p.inv_mass, &p.inv_inertia);
    p.v.par_iter_mut().zip(p.w.par_iter_mut()).enumerate().for_each(|(i, (v, w))| {
        if im[i] == 0.0 {
            return;
        }
        *v += h * im[i] * f[i];
        *w += h * ii[i] * t[i];
    });
}
