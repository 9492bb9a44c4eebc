//! Beetstra, van der Hoef & Kuipers (2007), "Drag force of intermediate
//! Reynolds number flow past mono- and bidisperse arrays of spheres",
//! AIChE J. 53(2), 489–501, doi 10.1002/aic.11065 (lattice-Boltzmann fit).
//!
//! ```text
//! phi = 1 - eps,  Re = eps rho |u - v| d / mu
//! F = 10 phi / eps^2 + eps^2 (1 + 1.5 sqrt(phi))
//!   + [0.413 Re / (24 eps^2)] [1/eps + 3 phi eps + 8.4 Re^-0.343]
//!     / [1 + 10^(3 phi) Re^(-(1 + 4 phi)/2)]
//! ```
//! Already in the normalisation of [`super`] (MODEL.md section 3; the same
//! formula and eps factors as MFiX `DRAG_BVK` and CFDEMcoupling
//! `BeetstraDrag`). Validity: fitted for `0.1 <= phi <= 0.6`,
//! `Re <= 1000`; the `phi -> 0` limit is an isolated sphere. The last term
//! vanishes as `Re -> 0` and is skipped at `Re = 0`. Dimensionless.

use super::{DragInput, DragLaw, LANES};
use crate::closures::math::{exp_n, ln_n};

/// The Beetstra et al. (2007) drag law.
#[derive(Debug, Clone, Copy, Default)]
pub struct Beetstra2007;

impl DragLaw for Beetstra2007 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        f_n([i.eps], [i.re])[0]
    }
    #[inline(always)]
    fn f_lanes(&self, eps: [f64; LANES], re: [f64; LANES]) -> [f64; LANES] {
        f_n(eps, re)
    }
}

/// `F` lane by lane, the powers of `Re` through one `ln Re` and two `exp`
/// ([`crate::closures::math`]: vector code, the same on every machine).
#[inline(always)]
fn f_n<const N: usize>(eps: [f64; N], re: [f64; N]) -> [f64; N] {
    let ln_re = ln_n(re);
    let mut a = [0.0; N];
    let mut b = [0.0; N];
    for l in 0..N {
        let phi = (1.0 - eps[l]).max(0.0);
        a[l] = -0.343 * ln_re[l];
        b[l] = 3.0 * phi * std::f64::consts::LN_10 - 0.5 * (1.0 + 4.0 * phi) * ln_re[l];
    }
    let (ea, eb) = (exp_n(a), exp_n(b));
    std::array::from_fn(|l| {
        let e = eps[l];
        let phi = (1.0 - e).max(0.0);
        let e2 = e * e;
        let f0 = 10.0 * phi / e2 + e2 * (1.0 + 1.5 * phi.sqrt());
        let num = 0.413 * re[l] / (24.0 * e2) * (1.0 / e + 3.0 * phi * e + 8.4 * ea[l]);
        let den = 1.0 + eb[l];
        // Re <= 0: the creeping-flow value (the lane's powers are not used).
        if re[l] <= 0.0 {
            f0
        } else {
            f0 + num / den
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(phi: f64, re: f64) -> f64 {
        Beetstra2007.f(DragInput { eps: 1.0 - phi, re })
    }

    /// The check values of MODEL.md section 3 (to their 6 digits).
    #[test]
    fn model_md_check_values() {
        for (phi, re, expect) in [
            (1e-6, 1e-6, 1.00151),
            (0.01, 10.0, 1.87289),
            (0.1, 100.0, 8.55375),
            (0.3, 50.0, 13.7603),
            (0.5, 10.0, 22.7740),
            (0.05, 500.0, 21.9690),
        ] {
            let v = f(phi, re);
            assert!((v - expect).abs() <= 6e-6 * expect, "F({phi}, {re}) = {v}, MODEL.md {expect}");
        }
    }

    /// Limits: Re -> 0 leaves the Stokes-flow part; the isolated sphere at Re -> 0 is Stokes drag.
    #[test]
    fn limits() {
        assert_eq!(f(0.0, 0.0), 1.0);
        let phi: f64 = 0.4;
        let eps = 0.6;
        let creeping = 10.0 * phi / (eps * eps) + eps * eps * (1.0 + 1.5 * phi.sqrt());
        assert_eq!(f(phi, 0.0), creeping);
        assert!((f(phi, 1e-12) - creeping).abs() < 1e-6);
    }
}
