//! Linear spring–dashpot with Coulomb friction.
//!
//! Cundall & Strack, Géotechnique 29 (1979) 47–65, in the form of Deen, van
//! Sint Annaland, van der Hoef & Kuipers, Chem. Eng. Sci. 62 (2007) 28–44
//! (MODEL.md section 6):
//! ```text
//! F_n   = -k_n delta n - eta_n v_n
//! F_t   = -k_t delta_t - eta_t v_t            (sticking, |F_t| <= mu |F_n|)
//! F_t   = -mu |F_n| t                          (sliding)
//! eta_n = -2 ln(e_n) sqrt(m_ab k_n) / sqrt(pi^2 + ln^2 e_n)
//! k_t   = (2/7) k_n (pi^2 + ln^2 e_t) / (pi^2 + ln^2 e_n)
//! eta_t = -2 ln(e_t) sqrt((2/7) m_ab k_t) / sqrt(pi^2 + ln^2 e_t)
//! t_c   = sqrt(m_ab (pi^2 + ln^2 e_n) / k_n)
//! ```
//! `k_t` makes the tangential oscillation of a sticking contact (effective
//! mass `(2/7) m_ab` for solid spheres) last exactly `t_c`, so a contact that
//! sticks throughout reverses its contact-point tangential velocity with
//! factor `e_t`. Valid for any overlap (the law is linear); stiffness in N/m.

use super::{damping_factor, Coefficients, ContactLaw};

/// Parameters and derived coefficients of the linear law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSpringDashpot {
    /// Normal stiffness, N/m.
    pub k_n: f64,
    /// Tangential stiffness, N/m.
    pub k_t: f64,
    /// `eta_n / sqrt(m_ab)`, sqrt(kg)/s... i.e. `damping_factor(e_n) sqrt(k_n)`.
    pub c_n: f64,
    /// `eta_t / sqrt(m_ab)`: `damping_factor(e_t) sqrt(2/7 k_t)`.
    pub c_t: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// `pi^2 + ln^2 e_n`, for the contact time.
    pub pi2_ln2_en: f64,
}

impl LinearSpringDashpot {
    /// Coefficients from `k_n` (N/m), `e_n`, `e_t` in (0, 1], `mu >= 0`.
    pub fn new(k_n: f64, e_n: f64, e_t: f64, mu: f64) -> Self {
        let pi2 = std::f64::consts::PI.powi(2);
        let ln_n = e_n.ln();
        let ln_t = e_t.ln();
        let k_t = 2.0 / 7.0 * k_n * (pi2 + ln_t * ln_t) / (pi2 + ln_n * ln_n);
        Self {
            k_n,
            k_t,
            c_n: damping_factor(e_n) * k_n.sqrt(),
            c_t: damping_factor(e_t) * (2.0 / 7.0 * k_t).sqrt(),
            mu,
            pi2_ln2_en: pi2 + ln_n * ln_n,
        }
    }

    /// Normal damping coefficient for effective mass `m_eff` (kg), kg/s.
    pub fn eta_n(&self, m_eff: f64) -> f64 {
        self.c_n * m_eff.sqrt()
    }

    /// Tangential damping coefficient for effective mass `m_eff` (kg), kg/s.
    pub fn eta_t(&self, m_eff: f64) -> f64 {
        self.c_t * m_eff.sqrt()
    }
}

impl ContactLaw for LinearSpringDashpot {
    #[inline(always)]
    fn coefficients(&self, _delta: f64, _r_eff: f64, m_eff: f64) -> Coefficients {
        let sm = m_eff.sqrt();
        Coefficients {
            k_n: self.k_n,
            eta_n: self.c_n * sm,
            k_t: self.k_t,
            eta_t: self.c_t * sm,
        }
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        self.mu
    }

    fn contact_time(&self, m_eff: f64, _r_eff: f64, _v: f64) -> f64 {
        (m_eff * self.pi2_ln2_en / self.k_n).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn riser_contact_times_match_model_md() {
        // MODEL.md: t_c = 4.98e-5 s between particles, 7.05e-5 s at a wall.
        let d: f64 = 0.85e-3;
        let m = 2500.0 * std::f64::consts::PI * d.powi(3) / 6.0;
        let pp = LinearSpringDashpot::new(1600.0, 0.96, 0.33, 0.15);
        let pw = LinearSpringDashpot::new(1600.0, 0.86, 0.33, 0.15);
        let tpp = pp.contact_time(m / 2.0, 0.0, 0.0);
        let tpw = pw.contact_time(m, 0.0, 0.0);
        assert!((tpp - 4.98e-5).abs() < 0.005e-5, "{tpp}");
        assert!((tpw - 7.05e-5).abs() < 0.005e-5, "{tpw}");
    }

    #[test]
    fn tangential_period_equals_normal_contact_time() {
        let law = LinearSpringDashpot::new(1600.0, 0.7, 0.33, 0.15);
        let m = 1e-6;
        let m_t = 2.0 / 7.0 * m;
        let eta_t = law.eta_t(m);
        let wd = (law.k_t / m_t - (eta_t / (2.0 * m_t)).powi(2)).sqrt();
        let tc = law.contact_time(m, 0.0, 0.0);
        assert!((std::f64::consts::PI / wd - tc).abs() < 1e-12 * tc);
    }
}
