//! Frössling (1938), "Über die Verdunstung fallender Tropfen", Gerlands
//! Beitr. Geophys. 52, 170–216: a single sphere,
//! ```text
//! Sh = 2 + 0.552 Re_s^(1/2) Sc^(1/3),   Re_s = rho |u - v| d / mu = Re / eps
//! ```
//! Validity: a single sphere, `2 < Re_s < 800`, `0.6 < Sc < 2.7`.
//! Dimensionless.

use super::{MassTransferInput, MassTransferLaw};

/// The Frössling single-sphere correlation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Froessling1938;

impl MassTransferLaw for Froessling1938 {
    #[inline]
    fn sh(&self, i: MassTransferInput) -> f64 {
        2.0 + 0.552 * (i.re.max(0.0) / i.eps).sqrt() * i.sc_cbrt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python one-liner
    /// (`2 + 0.552 (Re/eps)**0.5 Sc**(1/3)`, `Sc = 2e-5/(1.2*1.6e-5)`).
    #[test]
    fn check_values() {
        let sc: f64 = 2e-5 / (1.2 * 1.6e-5);
        for (eps, re, expect) in [(1.0, 10.0, 3.769492258), (0.9, 100.0, 7.898307525), (0.5, 300.0, 15.70642809)] {
            let v = Froessling1938.sh(MassTransferInput {
                eps,
                re,
                sc_cbrt: sc.cbrt(),
            });
            assert!((v - expect).abs() <= 1e-9 * expect, "{v} vs {expect}");
        }
    }
}
