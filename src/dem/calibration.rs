//! Step-consistent normal damping for the linear law under the `windowed`
//! integration (case key `particles.calibrate_damping`, on by default).
//!
//! The windowed scheme is second order, but its error constant grows with
//! the damping: the damping force is evaluated at the predicted velocity
//! `v(t+dt/2) + dt/2 F(t)/m`, which lags the true `v(t+dt)` by
//! `dt/2 (F(t+dt) - F(t))/m`. A lone contact at `dt = t_c/10` therefore
//! rebounds with `e_n` 3.6 % low for an input of 0.5 (0.6 % for 0.86),
//! whatever the start phase (the window makes the phase spread small,
//! +-0.2 %), and 0.15 % low at `t_c/50`.
//!
//! The restitution of the discrete scheme depends on two numbers only: the
//! damping ratio `zeta` of the law and `x = k_n dt^2 / m_eff = (omega dt)^2`
//! (the law is linear, so the impact speed scales out). For each `x` the
//! calibration finds the damping ratio `zeta'` whose discrete collision,
//! averaged over [`PHASES`] start phases spread evenly over a step,
//! rebounds with exactly the input `e_n`; the contact law then uses
//! `eta_n = (zeta'/zeta) eta_n(continuous)`, the factor read from a table
//! in `x` (linear interpolation, [`DAMPING_NODES`] nodes from 0 to the `x` of
//! `dt = t_c/5`, the largest step the case guard accepts, held constant
//! beyond). At `x -> 0` the factor tends to 1, so the model is unchanged in
//! the limit; at finite steps the restitution is the input one to the
//! scheme's phase spread (0.22 % at the worst of 64 phases at `t_c/10` for
//! `e_n = 0.5`, against 3.8 % uncalibrated: the unit test
//! `calibration_removes_the_damping_error`), which is what a user giving
//! `e_n` asks for. The factor is 0.95-0.97 at `t_c/10` for `e_n` from 0.5 to
//! 0.96: the predicted velocity over-damps.
//!
//! Limits: strongly damped contacts at large steps are out of the scheme's
//! reach (`e_n = 0.01` at `t_c/12`, `e_n = 0.2` at `t_c/5`): even a
//! damping ratio of 0.95 rebounds faster than asked. The case is then
//! refused with the restitution that can be reached, naming `e_n`; a smaller
//! `dt` or `calibrate_damping = false` runs it. A contact already inside
//! the impulse window at `t = 0` loses the part of its first window before
//! `t = 0` (a start-up effect the calibration does not cover).
//!
//! Choices, and why:
//! - The mean over start phases, not the worst: the start phase of real
//!   contacts is uniformly distributed, so the mean is the restitution a bed
//!   sees.
//! - Only the normal damping: the tangential restitution of a sticking
//!   contact is bounded by Coulomb sliding in most impacts and checked
//!   against its own reference (the oblique impacts).
//! - Only `windowed` and the linear law: `classic` exists to reproduce
//!   LIGGGHTS step for step, and the Hertz law's restitution depends on the
//!   impact speed, so one factor per `x` does not exist.
//! - Undamped contacts (`e_n = 1`) are left alone, so energy tests stay
//!   undamped.
//!
//! [`discrete_restitution`] replays the kernel's arithmetic for one contact
//! (kick, drift, window, predicted velocity, kick); the unit test
//! `replica_matches_the_dem` holds it to the real DEM's head-on collision.

use crate::closures::contact::{CalibratedLinear, DampingTable, LinearSpringDashpot, DAMPING_NODES};

/// Start phases the restitution is averaged over.
pub const PHASES: usize = 16;

/// Rebound factor of one windowed linear contact in units `k_n = m_eff = 1`,
/// approach speed 1: damping `eta = two_zeta`, step `dt = sqrt(x)`, the
/// contact starting `phase` (0..1) of a step after the first step boundary
/// past one step of gap.
pub fn discrete_restitution(two_zeta: f64, x: f64, phase: f64) -> f64 {
    let dt = x.sqrt();
    let h = 0.5 * dt;
    // Overlap (negative: gap), its rate, and the force on the overlap.
    let (mut psi, mut v, mut f) = (-dt * (1.0 + phase), 1.0f64, 0.0f64);
    let mut touched = false;
    // The contact's window state, as the kernels keep it.
    let mut band = 0.0;
    // Far more steps than any contact accepted by the guards lasts.
    for _ in 0..1_000_000 {
        let vh = v + h * f;
        psi += dt * vh;
        let u = vh + h * f;
        f = match super::contacts::window(psi, u, dt, true, &mut band) {
            Some(w) => w.frac * (-w.delta - w.dashpot(two_zeta) * u),
            None => 0.0,
        };
        v = vh + h * f;
        touched |= f != 0.0;
        if touched && f == 0.0 && psi < 0.0 {
            return -v;
        }
    }
    f64::NAN
}

/// Mean of [`discrete_restitution`] over the [`PHASES`] start phases.
pub fn mean_restitution(two_zeta: f64, x: f64) -> f64 {
    (0..PHASES)
        .map(|p| discrete_restitution(two_zeta, x, (p as f64 + 0.5) / PHASES as f64))
        .sum::<f64>()
        / PHASES as f64
}

/// The factor on the damping that makes the mean discrete restitution at
/// `x` equal `e` (the target), for the continuous `two_zeta`; bisection on a
/// bracket in which the restitution falls monotonically with the damping
/// (from a quarter of the damping up to a damping ratio of 0.95: near
/// critical damping the overlap no longer returns to zero).
pub fn damping_factor_at(e: f64, two_zeta: f64, x: f64) -> Result<f64, String> {
    let (mut lo, mut hi) = (0.25f64, 1.9 / two_zeta);
    let g = |r: f64| mean_restitution(r * two_zeta, x) - e;
    let (glo, ghi) = (g(lo), g(hi));
    if !(glo > 0.0 && ghi < 0.0) {
        return Err(format!(
            "the windowed scheme cannot rebound with e_n = {e} at (omega dt)^2 = {x:.3}: from {lo} times the continuous damping up to a damping ratio of {:.2} its mean restitution runs from {:.4} to {:.4}",
            0.5 * hi * two_zeta,
            glo + e,
            ghi + e
        ));
    }
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// `law` with its normal damping calibrated for step `dt` (s); `None` if
/// it is undamped. The table spans the effective masses from `m_eff_min`
/// (kg, the lightest contact of the case, computed as the kernels compute
/// it, so that their shortcut for it hits) up.
pub fn calibrate(law: &LinearSpringDashpot, e_n: f64, dt: f64, m_eff_min: f64) -> Result<Option<CalibratedLinear>, String> {
    let x_max = law.k_n * dt * dt / m_eff_min;
    if law.c_n <= 0.0 || !(x_max > 0.0 && x_max.is_finite()) {
        return Ok(None);
    }
    let two_zeta = law.c_n / law.k_n.sqrt();
    let dx = x_max / (DAMPING_NODES - 1) as f64;
    let mut factor = [1.0; DAMPING_NODES];
    for (i, fac) in factor.iter_mut().enumerate().skip(1) {
        *fac = damping_factor_at(e_n, two_zeta, i as f64 * dx)?;
    }
    Ok(Some(CalibratedLinear {
        law: *law,
        table: DampingTable {
            k_dt2: law.k_n * dt * dt,
            inv_dx: 1.0 / dx,
            factor,
        },
        m_fast: m_eff_min,
        c_n_fast: law.c_n * factor[DAMPING_NODES - 1],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closures::contact::{damping_factor, ContactLaw};

    /// Worst relative restitution error over 64 phases with `factor`.
    fn worst(e: f64, x: f64, factor: f64) -> f64 {
        (0..64)
            .map(|p| (discrete_restitution(factor * damping_factor(e), x, p as f64 / 64.0) - e).abs() / e)
            .fold(0.0, f64::max)
    }

    /// `(omega dt)^2` at `dt = dt_over_tc t_c`, `t_c = pi / (omega sqrt(1 - zeta^2))`.
    fn x_of(e: f64, dt_over_tc: f64) -> f64 {
        let z = 0.5 * damping_factor(e);
        (std::f64::consts::PI * dt_over_tc).powi(2) / (1.0 - z * z)
    }

    #[test]
    fn calibration_removes_the_damping_error() {
        // Issue 2's head-on requirement: within 0.5 % at dt = t_c/10.
        for e in [0.5, 0.86, 0.96] {
            let x = x_of(e, 0.1);
            let r = damping_factor_at(e, damping_factor(e), x).unwrap();
            let (b, a) = (worst(e, x, 1.0), worst(e, x, r));
            eprintln!("e {e}: worst error {b} uncalibrated, {a} with factor {r}");
            assert!(a < 0.005 && a < b / 3.0, "e {e}: worst error {b} uncalibrated, {a} with factor {r}");
            assert!(r < 1.0, "the discrete scheme over-damps: {r}");
        }
    }

    /// Calibrated at `dt_over_tc`, and the table read between its nodes
    /// (at 0.55 of the largest `x`): the mean restitution there against `e`.
    fn table_error(e: f64, dt_over_tc: f64) -> Result<f64, String> {
        let law = LinearSpringDashpot::new(1600.0, e, 1.0, 0.0);
        let m = 1e-6;
        let t_c = law.contact_time(m, 0.0, 0.0);
        let t = calibrate(&law, e, dt_over_tc * t_c, m)?.unwrap().table;
        // m / 0.55 puts x = 0.55 x_max between nodes 8 and 9.
        let x = 0.55 * t.k_dt2 / m;
        Ok((mean_restitution(t.factor(m / 0.55) * damping_factor(e), x) - e).abs() / e)
    }

    #[test]
    fn calibrates_over_the_range_of_e() {
        // Up to the largest step the case guard accepts, for e_n >= 0.3;
        // up to t_c/10 from e_n = 0.05.
        for (e, f) in [
            (0.3, 0.2),
            (0.5, 0.2),
            (0.7, 0.2),
            (0.86, 0.2),
            (0.96, 0.2),
            (0.99, 0.2),
            (0.999, 0.2),
            (0.05, 0.1),
            (0.1, 0.1),
            (0.2, 0.1),
        ] {
            let err = table_error(e, f).unwrap_or_else(|err| panic!("e {e} at t_c*{f}: {err}"));
            assert!(err < 5e-4, "e {e} at t_c*{f}: mean restitution off by {err} between nodes");
        }
        // Strong damping at large steps is out of the scheme's reach: a clear error.
        let err = table_error(0.01, 0.2).unwrap_err();
        assert!(err.contains("e_n = 0.01"), "{err}");
    }

    #[test]
    fn undamped_law_is_left_alone() {
        let law = LinearSpringDashpot::new(1600.0, 1.0, 1.0, 0.3);
        assert_eq!(calibrate(&law, 1.0, 1e-6, 1e-6).unwrap(), None);
    }
}
