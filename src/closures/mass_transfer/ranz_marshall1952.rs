//! Ranz & Marshall (1952), "Evaporation from drops", Chem. Eng. Prog. 48,
//! 141–146 and 173–180: a single sphere,
//! ```text
//! Sh = 2 + 0.6 Re_s^(1/2) Sc^(1/3),   Re_s = rho |u - v| d / mu = Re / eps
//! ```
//! Validity: a single sphere, `0 < Re_s < 200`, `0 < Sc < 250`.
//! Dimensionless.

use super::{MassTransferInput, MassTransferLaw};

/// The Ranz–Marshall single-sphere correlation.
#[derive(Debug, Clone, Copy, Default)]
pub struct RanzMarshall1952;

impl MassTransferLaw for RanzMarshall1952 {
    #[inline]
    fn sh(&self, i: MassTransferInput) -> f64 {
        2.0 + 0.6 * (i.re.max(0.0) / i.eps).sqrt() * i.sc_cbrt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python one-liner
    /// (`2 + 0.6 (Re/eps)**0.5 Sc**(1/3)`, `Sc = 2e-5/(1.2*1.6e-5)`).
    #[test]
    fn check_values() {
        let sc: f64 = 2e-5 / (1.2 * 1.6e-5);
        for (eps, re, expect) in [(1.0, 10.0, 3.92336115), (0.9, 100.0, 8.411203832), (0.5, 300.0, 16.8982914)] {
            let v = RanzMarshall1952.sh(MassTransferInput {
                eps,
                re,
                sc_cbrt: sc.cbrt(),
            });
            assert!((v - expect).abs() <= 1e-9 * expect, "{v} vs {expect}");
        }
    }
}
