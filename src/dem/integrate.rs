//! Time integration: velocity Verlet for translation and rotation (second
//! order, time-reversible for conservative forces).
//!
//! One step of length `dt`:
//! ```text
//! v(t+dt/2) = v(t) + dt/2 F(t)/m           w(t+dt/2) = w(t) + dt/2 T(t)/I      (kick)
//! x(t+dt)   = x(t) + dt v(t+dt/2)                                              (drift)
//! F(t+dt), T(t+dt) from x(t+dt) and the half-step velocities
//! v(t+dt)   = v(t+dt/2) + dt/2 F(t+dt)/m   w(t+dt) = w(t+dt/2) + dt/2 T(t+dt)/I (kick)
//! ```
//! The velocity-dependent contact damping sees the half-step velocity, as in
//! LIGGGHTS's `fix nve/sphere`, so the two codes integrate a contact the same
//! way. `I = (2/5) m R^2`; frozen particles (`inv_mass = 0`) do not move.

use super::particles::Particles;
use rayon::prelude::*;

/// First half kick and drift.
pub fn kick_drift(p: &mut Particles, dt: f64) {
    let h = 0.5 * dt;
    let (f, t, im, ii) = (&p.f, &p.t, &p.inv_mass, &p.inv_inertia);
    p.x.par_iter_mut().zip(p.v.par_iter_mut()).zip(p.w.par_iter_mut()).enumerate().for_each(|(i, ((x, v), w))| {
        if im[i] == 0.0 {
            return;
        }
        *v += h * im[i] * f[i];
        *w += h * ii[i] * t[i];
        *x += dt * *v;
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
