//! Di Felice (1994), "The voidage function for fluid–particle interaction
//! systems", Int. J. Multiphase Flow 20(1), 153–159.
//! ```text
//! F_drag = (1/2) C_d rho (pi d^2 / 4) eps^2 |u - v| (u - v) eps^-chi
//! C_d    = (0.63 + 4.8 / sqrt(Re))^2                      (Dallavalle)
//! chi    = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2)
//! Re     = eps rho |u - v| d / mu
//! ```
//! (the unhindered drag at the superficial slip `eps (u - v)` times the
//! voidage function `eps^-chi`). In [`super`]'s normalisation
//! `F = C_d Re eps^-chi / 24`. Validity: `0.01 < Re < 1e4` (Di Felice's data),
//! all voidages of fluidisation. At `Re -> 0` the Dallavalle `C_d` gives
//! `F -> 0.96` for a single sphere; `Re` is floored at 1e-12 so that `chi` is
//! defined (F is then its creeping-flow value). Dimensionless.

use super::{DragInput, DragLaw};

/// The Di Felice drag law.
#[derive(Debug, Clone, Copy, Default)]
pub struct DiFelice1994;

impl DragLaw for DiFelice1994 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        let re = i.re.max(1e-12);
        let x = 1.5 - re.log10();
        let chi = 3.7 - 0.65 * (-0.5 * x * x).exp();
        let s = 0.63 * re.sqrt() + 4.8; // sqrt(C_d Re)
        s * s / 24.0 * i.eps.powf(-chi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python one-liner from the
    /// paper's formulas (`(0.63 + 4.8/sqrt(Re))**2 * Re/24 * eps**-chi`).
    #[test]
    fn check_values() {
        for (eps, re, expect) in [
            (0.4, 1.0, 30.04633575),
            (0.45, 50.0, 41.17562104),
            (0.6, 10.0, 9.49285805),
            (0.9, 100.0, 7.136575793),
            (0.99, 500.0, 15.37773288),
            (0.7, 2000.0, 161.9543206),
        ] {
            let v = DiFelice1994.f(DragInput { eps, re });
            assert!((v - expect).abs() <= 1e-9 * expect, "F({eps}, {re}) = {v}, expected {expect}");
        }
    }

    #[test]
    fn limits() {
        // Creeping single sphere: 4.8^2 / 24 = 0.96.
        let v = DiFelice1994.f(DragInput { eps: 1.0, re: 0.0 });
        assert!((v - 0.96).abs() < 1e-5, "{v}");
        // chi -> 3.7 far from Re = 10^1.5: the Richardson–Zaki-like exponent.
        let a = DiFelice1994.f(DragInput { eps: 0.5, re: 1e-8 });
        let b = DiFelice1994.f(DragInput { eps: 1.0, re: 1e-8 });
        assert!((a / b - 0.5f64.powf(-3.7)).abs() < 1e-3 * a / b);
    }
}
