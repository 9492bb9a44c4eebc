//! Hertz–Mindlin (no-slip) contact with restitution-based damping.
//!
//! Normal force after Hertz (1882), tangential stiffness after Mindlin (1949),
//! damping after Tsuji, Tanaka & Ishida, Powder Technol. 71 (1992) 239–250, in
//! the form LIGGGHTS 3.8 uses for `model hertz tangential history`:
//! ```text
//! E*  = E / (2 (1 - nu^2))            (two bodies of one material, walls included)
//! G*  = E / (4 (2 - nu)(1 + nu))
//! S_n = 2 E* sqrt(R* delta),  S_t = 8 G* sqrt(R* delta)
//! k_n = (4/3) E* sqrt(R* delta),  k_t = S_t
//! beta = ln e / sqrt(ln^2 e + pi^2)
//! eta_n = -2 sqrt(5/6) beta sqrt(S_n m*),  eta_t = -2 sqrt(5/6) beta sqrt(S_t m*)
//! F_n = -k_n delta n - eta_n v_n,  F_t = -k_t delta_t - eta_t v_t (Coulomb-limited)
//! ```
//! Units: E in Pa, lengths in m, forces in N. The wall is treated as the same
//! material with infinite radius and mass (`R* = R`, `m* = m`), as LIGGGHTS does.
//! Contact time (undamped estimate, Johnson 1985): `2.87 (m*^2 / (R* E*^2 v))^(1/5)`.

use super::{Coefficients, ContactLaw};

/// Parameters of the Hertz–Mindlin law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzMindlin {
    /// Effective Young's modulus E*, Pa.
    pub e_star: f64,
    /// Effective shear modulus G*, Pa.
    pub g_star: f64,
    /// `-2 sqrt(5/6) beta` (dimensionless, >= 0).
    pub c_damp: f64,
    /// Friction coefficient.
    pub mu: f64,
}

impl HertzMindlin {
    /// Between two bodies of the same material (a particle pair, or a particle
    /// and a wall of its material, as LIGGGHTS combines them).
    pub fn new(youngs_modulus: f64, poisson: f64, e_n: f64, mu: f64) -> Self {
        let e_star = youngs_modulus / (2.0 * (1.0 - poisson * poisson));
        let g_star = youngs_modulus / (4.0 * (2.0 - poisson) * (1.0 + poisson));
        let l = e_n.ln();
        let beta = l / (l * l + std::f64::consts::PI.powi(2)).sqrt();
        Self {
            e_star,
            g_star,
            c_damp: -2.0 * (5.0f64 / 6.0).sqrt() * beta,
            mu,
        }
    }
}

impl ContactLaw for HertzMindlin {
    #[inline(always)]
    fn coefficients(&self, delta: f64, r_eff: f64, m_eff: f64) -> Coefficients {
        let a = (r_eff * delta).sqrt();
        let s_n = 2.0 * self.e_star * a;
        let s_t = 8.0 * self.g_star * a;
        Coefficients {
            k_n: 4.0 / 3.0 * self.e_star * a,
            eta_n: self.c_damp * (s_n * m_eff).sqrt(),
            k_t: s_t,
            eta_t: self.c_damp * (s_t * m_eff).sqrt(),
        }
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        self.mu
    }

    fn contact_time(&self, m_eff: f64, r_eff: f64, v_impact: f64) -> f64 {
        2.87 * (m_eff * m_eff / (r_eff * self.e_star * self.e_star * v_impact.max(1e-12))).powf(0.2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closures::contact::{ContactInput, TangentialRule, Vec3};

    /// One normal impact integrated with a tiny step: an undamped Hertz
    /// contact (e = 1) returns the impact speed and lasts Johnson's
    /// 2.868 (m*^2 / (R* E*^2 v))^(1/5); a damped one loses energy.
    fn impact(e: f64) -> (f64, f64, f64) {
        let law = HertzMindlin::new(5e6, 0.45, e, 0.0);
        let (m, r, v0) = (8e-7, 4.25e-4, 1.0);
        let h = law.contact_time(m, r, v0) / 1e5;
        let (mut delta, mut rate, mut t) = (0.0f64, v0, 0.0);
        let mut hist = Vec3::zeros();
        loop {
            let n = Vec3::new(0.0, 0.0, -1.0);
            let input = ContactInput {
                delta,
                n,
                v_n: n * rate,
                v_t: Vec3::zeros(),
                m_eff: m,
                r_eff: r,
                dt: h,
                rule: TangentialRule::Spec,
            };
            let f = law.force(&input, &mut hist).force;
            rate -= f.z / m * h; // the force along +z decelerates the approach
            delta += rate * h;
            t += h;
            if delta <= 0.0 && t > h * 10.0 {
                break;
            }
        }
        (-rate / v0, t, law.contact_time(m, r, v0))
    }

    #[test]
    fn undamped_hertz_impact_matches_johnson() {
        let (e, t, t_est) = impact(1.0);
        assert!((e - 1.0).abs() < 1e-3, "e = {e}");
        assert!((t - t_est).abs() < 0.005 * t_est, "t = {t}, estimate {t_est}");
    }

    #[test]
    fn damped_hertz_impact_dissipates() {
        let (e, _, _) = impact(0.7);
        assert!(e > 0.5 && e < 0.85, "e = {e}");
    }
}
