//! Wen & Yu (1966), "Mechanics of fluidization", Chem. Eng. Prog. Symp.
//! Ser. 62(62), 100–111; in the form of Gidaspow (1994, eq. 5.42) and MFiX:
//! ```text
//! beta = (3/4) C_d eps (1 - eps) rho |u - v| / d * eps^-2.65
//! C_d  = 24/Re (1 + 0.15 Re^0.687)   (Re < 1000),   0.44 (Re >= 1000)
//! Re   = eps rho |u - v| d / mu
//! ```
//! Converted to [`super`]'s `F = beta d^2 / (18 mu eps (1 - eps))`:
//! `F = (C_d Re / 24) eps^-3.65`. Validity: dilute to moderately dense
//! suspensions (`eps >~ 0.8`; Wen and Yu fitted `0.4 < eps < 1` fluidisation
//! data, and the law underestimates packed-bed drag). Single-sphere limit:
//! Schiller–Naumann. Dimensionless.

use super::{schiller_naumann_factor, DragInput, DragLaw};

/// The Wen–Yu drag law.
#[derive(Debug, Clone, Copy, Default)]
pub struct WenYu1966;

impl DragLaw for WenYu1966 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        schiller_naumann_factor(i.re) * i.eps.powf(-3.65)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently from the formula above with a
    /// Python one-liner (`(1 + 0.15 Re**0.687) * eps**-3.65`, Newton regime
    /// `0.44 Re / 24`).
    #[test]
    fn check_values() {
        for (eps, re, expect) in [
            (0.4, 1.0, 32.59709304),
            (0.45, 50.0, 59.09032846),
            (0.6, 10.0, 11.16082572),
            (0.9, 100.0, 6.682197037),
            (0.99, 500.0, 12.16019212),
            (0.7, 2000.0, 134.7918346),
        ] {
            let v = WenYu1966.f(DragInput { eps, re });
            assert!((v - expect).abs() <= 1e-9 * expect, "F({eps}, {re}) = {v}, expected {expect}");
        }
    }

    #[test]
    fn limits() {
        // Single sphere: Schiller–Naumann; creeping flow: Stokes.
        assert_eq!(WenYu1966.f(DragInput { eps: 1.0, re: 0.0 }), 1.0);
        let v = WenYu1966.f(DragInput { eps: 1.0, re: 100.0 });
        assert!((v - (1.0 + 0.15 * 100f64.powf(0.687))).abs() < 1e-12);
    }
}
