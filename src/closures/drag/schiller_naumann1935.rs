//! Schiller & Naumann (1935), "A drag coefficient correlation", VDI Zeitung
//! 77, 318–320 (as usually quoted, with the Newton-regime cap):
//! ```text
//! C_d = 24/Re_s (1 + 0.15 Re_s^0.687)   (Re_s < 1000),   0.44 (Re_s >= 1000)
//! F_drag = (C_d Re_s / 24) 3 pi mu d (u - v),   Re_s = rho |u - v| d / mu
//! ```
//! A single sphere in an unbounded fluid: no voidage function. With
//! `Re_s = Re / eps`, [`super`]'s normalisation gives
//! `F = (C_d Re_s / 24) / eps`, so that `F_drag` does not depend on `eps`.
//! Validity: `Re_s < 2e5` (below the drag crisis), within about 5 % of the
//! standard drag curve up to `Re_s = 800`. Dimensionless.

use super::{schiller_naumann_factor, DragInput, DragLaw};

/// The Schiller–Naumann single-sphere drag law.
#[derive(Debug, Clone, Copy, Default)]
pub struct SchillerNaumann1935;

impl DragLaw for SchillerNaumann1935 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        schiller_naumann_factor(i.re / i.eps) / i.eps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python one-liner
    /// (`(1 + 0.15 (Re/eps)**0.687) / eps`, Newton regime `0.44 Re/eps/24/eps`).
    #[test]
    fn check_values() {
        for (eps, re, expect) in [
            (0.4, 1.0, 3.203746185),
            (0.45, 50.0, 10.70062689),
            (0.6, 10.0, 3.393896377),
            (0.9, 100.0, 5.350313445),
            (0.99, 500.0, 11.91563859),
            (0.7, 2000.0, 74.82993197),
        ] {
            let v = SchillerNaumann1935.f(DragInput { eps, re });
            assert!((v - expect).abs() <= 1e-9 * expect, "F({eps}, {re}) = {v}, expected {expect}");
        }
    }

    /// The drag force `3 pi mu d eps F (u - v)` does not depend on `eps` at fixed slip.
    #[test]
    fn no_voidage_dependence() {
        let re_s = 37.0;
        let force = |eps: f64| eps * SchillerNaumann1935.f(DragInput { eps, re: eps * re_s });
        assert!((force(0.5) - force(1.0)).abs() < 1e-12 * force(1.0));
    }
}
