//! Gunn (1978), "Transfer of heat or mass to particles in fixed and fluidised
//! beds", Int. J. Heat Mass Transfer 21, 467–476, eq. 22 (written for the
//! Nusselt number; by the heat–mass analogy for Sherwood):
//! ```text
//! Sh = (7 - 10 eps + 5 eps^2)(1 + 0.7 Re^0.2 Sc^(1/3))
//!    + (1.33 - 2.4 eps + 1.2 eps^2) Re^0.7 Sc^(1/3)
//! ```
//! with `Re = eps rho |u - v| d / mu` (the drag's Reynolds number, MODEL.md
//! section 4) and `Sc = mu / (rho D_AB)`. Validity: `0.35 <= eps <= 1`,
//! `Re` up to 1e5. At `eps = 1`, `Re = 0`: `Sh = 2`. Dimensionless.

use super::{MassTransferInput, MassTransferLaw, LANES};
use crate::closures::math::{exp_n, ln_n};

/// The Gunn (1978) correlation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Gunn1978;

impl MassTransferLaw for Gunn1978 {
    #[inline]
    fn sh(&self, i: MassTransferInput) -> f64 {
        sh_n([i.eps], [i.re], i.sc_cbrt)[0]
    }
    #[inline(always)]
    fn sh_lanes(&self, eps: [f64; LANES], re: [f64; LANES], sc_cbrt: f64) -> [f64; LANES] {
        sh_n(eps, re, sc_cbrt)
    }
}

/// `Sh` lane by lane: `Re^0.2 = exp(0.2 ln Re)` ([`crate::closures::math`],
/// zero at `Re = 0`) and `Re^0.7 = Re^0.2 sqrt(Re)`.
#[inline(always)]
fn sh_n<const N: usize>(eps: [f64; N], re: [f64; N], sc3: f64) -> [f64; N] {
    let re = re.map(|r| r.max(0.0));
    let ln_re = ln_n(re);
    let re02 = exp_n(ln_re.map(|v| 0.2 * v));
    std::array::from_fn(|l| {
        let e = eps[l];
        let re07 = re02[l] * re[l].sqrt();
        (7.0 - 10.0 * e + 5.0 * e * e) * (1.0 + 0.7 * re02[l] * sc3) + (1.33 - 2.4 * e + 1.2 * e * e) * re07 * sc3
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The check values of MODEL.md section 4 (`Sc = 1.0417` from
    /// `mu = 2e-5`, `rho = 1.2`, `D_AB = 1.6e-5`).
    #[test]
    fn model_md_check_values() {
        let sc: f64 = 2e-5 / (1.2 * 1.6e-5);
        for (eps, re, expect) in [
            (0.6, 10.0, 7.585),
            (0.45, 20.0, 12.119),
            (0.95, 300.0, 13.788),
            (0.99, 1000.0, 24.257),
        ] {
            let v = Gunn1978.sh(MassTransferInput {
                eps,
                re,
                sc_cbrt: sc.cbrt(),
            });
            assert!((v - expect).abs() <= 5e-4, "Sh({eps}, {re}) = {v}, MODEL.md {expect}");
        }
    }

    /// No flow: `Sh = 7 - 10 eps + 5 eps^2` (2 for a single sphere, 3.8 at eps = 0.4).
    #[test]
    fn no_flow_limit() {
        let v = Gunn1978.sh(MassTransferInput {
            eps: 0.4,
            re: 0.0,
            sc_cbrt: 1.0,
        });
        assert!((v - 3.8).abs() < 1e-12);
    }
}
