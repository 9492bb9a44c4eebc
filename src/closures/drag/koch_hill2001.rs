//! Hill, Koch & Ladd (2001), "The first effects of fluid inertia on flows in
//! ordered and random arrays of spheres" and "Moderate-Reynolds-number flows
//! in ordered and random arrays of spheres", J. Fluid Mech. 448, 213–241 and
//! 243–278 (lattice-Boltzmann fits), in the blended, continuous form of
//! Benyahia, Syamlal & O'Brien (2006), Powder Technol. 162, 166–174, which is
//! the form MFiX implements (`DRAG_KOCH_HILL`):
//! ```text
//! phi = 1 - eps,  Re_kh = Re / 2 (radius based),  w = exp(-10 (0.4 - phi) / phi)
//! F_0 = (1 - w) [1 + 3 sqrt(phi/2) + (135/64) phi ln phi + 17.14 phi]
//!             / [1 + 0.681 phi - 8.48 phi^2 + 8.16 phi^3] + w 10 phi / eps^3   (0.01 < phi < 0.4)
//!     = 10 phi / eps^3                                                       (phi >= 0.4)
//! F_1 = sqrt(2/phi) / 40  (0.01 < phi <= 0.1),   0.11 + 5.1e-4 exp(11.6 phi)  (phi > 0.1)
//! F_2 = (1 - w) [1 + 3 sqrt(phi/2) + (135/64) phi ln phi + 17.89 phi]
//!             / [1 + 0.681 phi - 11.03 phi^2 + 15.41 phi^3] + w 10 phi / eps^3   (phi < 0.4)
//!     = 10 phi / eps^3                                                       (phi >= 0.4)
//! F_3 = 0.9351 phi + 0.03667  (phi < 0.0953),   0.0673 + 0.212 phi + 0.0232 / eps^5
//! F_KH = 1 + (3/8) Re_kh      (phi <= 0.01, Re_kh <= (F_2 - 1)/(3/8 - F_3))
//!      = F_0 + F_1 Re_kh^2    (phi >  0.01, Re_kh <= [F_3 + sqrt(F_3^2 - 4 F_1 (F_0 - F_2))] / (2 F_1))
//!      = F_2 + F_3 Re_kh      (otherwise)
//! beta = 18 mu eps^2 phi F_KH / d^2
//! ```
//! so in [`super`]'s normalisation `F = eps F_KH`. Validity: `phi` up to
//! random close packing, `Re_kh` up to about 100 (the fits' range; beyond it
//! the linear branch is an extrapolation). Dimensionless.

use super::{DragInput, DragLaw};

/// The Koch–Hill drag law (Benyahia et al. 2006 blend).
#[derive(Debug, Clone, Copy, Default)]
pub struct KochHill2001;

impl DragLaw for KochHill2001 {
    #[inline]
    fn f(&self, i: DragInput) -> f64 {
        let eps = i.eps;
        let phi = (1.0 - eps).max(0.0);
        let rek = 0.5 * i.re;
        let w = if phi > 0.0 { (-10.0 * (0.4 - phi) / phi).exp() } else { 0.0 };
        let plogp = if phi > 0.0 { phi * phi.ln() } else { 0.0 };
        let dense = 10.0 * phi / (eps * eps * eps);
        let sq = (0.5 * phi).sqrt();
        let f2 = if phi < 0.4 {
            (1.0 - w) * (1.0 + 3.0 * sq + 135.0 / 64.0 * plogp + 17.89 * phi)
                / (1.0 + 0.681 * phi - 11.03 * phi * phi + 15.41 * phi.powi(3))
                + w * dense
        } else {
            dense
        };
        let f3 = if phi < 0.0953 {
            0.9351 * phi + 0.03667
        } else {
            0.0673 + 0.212 * phi + 0.0232 / eps.powi(5)
        };
        let f_kh = if phi <= 0.01 {
            let t1 = (f2 - 1.0) / (3.0 / 8.0 - f3);
            if rek <= t1 {
                1.0 + 3.0 / 8.0 * rek
            } else {
                f2 + f3 * rek
            }
        } else {
            let f0 = if phi < 0.4 {
                (1.0 - w) * (1.0 + 3.0 * sq + 135.0 / 64.0 * plogp + 17.14 * phi)
                    / (1.0 + 0.681 * phi - 8.48 * phi * phi + 8.16 * phi.powi(3))
                    + w * dense
            } else {
                dense
            };
            let f1 = if phi <= 0.1 {
                (2.0 / phi).sqrt() / 40.0
            } else {
                0.11 + 5.1e-4 * (11.6 * phi).exp()
            };
            let t2 = (f3 + (f3 * f3 - 4.0 * f1 * (f0 - f2)).sqrt()) / (2.0 * f1);
            if rek <= t2 {
                f0 + f1 * rek * rek
            } else {
                f2 + f3 * rek
            }
        };
        eps * f_kh
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check values computed independently with a Python transcription of the
    /// formulas above (Benyahia et al. 2006, Table 1).
    #[test]
    fn check_values() {
        for (eps, re, expect) in [
            (0.4, 1.0, 37.56473531),
            (0.45, 50.0, 43.37355416),
            (0.6, 10.0, 12.46247284),
            (0.9, 100.0, 8.500913078),
            (0.99, 500.0, 12.66386188),
            (0.7, 2000.0, 195.7523999),
        ] {
            let v = KochHill2001.f(DragInput { eps, re });
            assert!((v - expect).abs() <= 1e-9 * expect, "F({eps}, {re}) = {v}, expected {expect}");
        }
    }

    /// Creeping flow in a dense bed: `F_KH = 10 phi / eps^3` (Carman–Kozeny-like);
    /// an isolated sphere at Re -> 0: Stokes.
    #[test]
    fn limits() {
        let eps: f64 = 0.5;
        let v = KochHill2001.f(DragInput { eps, re: 0.0 });
        assert!((v - eps * 10.0 * 0.5 / eps.powi(3)).abs() < 1e-12);
        assert!((KochHill2001.f(DragInput { eps: 1.0, re: 0.0 }) - 1.0).abs() < 1e-15);
    }
}
