//! Gidaspow (1994), "Multiphase flow and fluidization", Academic Press,
//! eqs. 5.42–5.43 (after Ding & Gidaspow, AIChE J. 36 (1990) 523): the Ergun
//! (1952) equation in the dense range and Wen–Yu in the dilute one,
//! ```text
//! eps <  0.8:  beta = 150 (1 - eps)^2 mu / (eps d^2) + 1.75 (1 - eps) rho |u - v| / d
//! eps >= 0.8:  Wen–Yu (see wen_yu1966.rs)
//! ```
//! In [`super`]'s normalisation, with `Re = eps rho |u - v| d / mu`:
//! `F = 150 (1 - eps) / (18 eps^2) + 1.75 Re / (18 eps^2)` for `eps < 0.8`.
//! The switch at 0.8 is discontinuous (as in the original). In a fixed bed
//! this law gives exactly the Ergun pressure drop. Dimensionless.

use super::{DragInput, DragLaw, WenYu1966};

/// The Gidaspow drag law.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gidaspow1994;

/// The voidage below which the Ergun branch is used.
pub const ERGUN_BELOW: f64 = 0.8;

impl DragLaw for Gidaspow1994 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        if i.eps < ERGUN_BELOW {
            let e2 = i.eps * i.eps;
            150.0 * (1.0 - i.eps) / (18.0 * e2) + 1.75 * i.re / (18.0 * e2)
        } else {
            WenYu1966.f(i)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python one-liner from the
    /// formulas above (Ergun branch below 0.8, Wen–Yu at and above).
    #[test]
    fn check_values() {
        for (eps, re, expect) in [
            (0.4, 1.0, 31.85763889),
            (0.45, 50.0, 46.63923182),
            (0.6, 10.0, 11.95987654),
            (0.9, 100.0, 6.682197037),
            (0.99, 500.0, 12.16019212),
            (0.7, 2000.0, 401.9274376),
        ] {
            let v = Gidaspow1994.f(DragInput { eps, re });
            assert!((v - expect).abs() <= 1e-9 * expect, "F({eps}, {re}) = {v}, expected {expect}");
        }
    }

    /// The Ergun pressure gradient `150 phi^2 mu U / (eps^3 d^2) + 1.75 phi rho U^2 / (eps^3 d)`
    /// follows from `-dp/dz = 18 mu phi F U / (eps d^2)`.
    #[test]
    fn ergun_pressure_drop() {
        let (eps, mu, rho, d, u_s): (f64, f64, f64, f64, f64) = (0.42, 2e-5, 1.2, 8.5e-4, 0.3);
        let phi = 1.0 - eps;
        let re = rho * u_s * d / mu;
        let f = Gidaspow1994.f(DragInput { eps, re });
        let dpdz = 18.0 * mu * phi * f * u_s / (eps * d * d);
        let ergun = 150.0 * phi * phi * mu * u_s / (eps.powi(3) * d * d) + 1.75 * phi * rho * u_s * u_s / (eps.powi(3) * d);
        assert!((dpdz - ergun).abs() < 1e-12 * ergun);
    }
}
