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

/// Nodes of a [`DampingTable`].
pub const DAMPING_NODES: usize = 17;

/// The factor on `eta_n` that makes the discrete restitution of a step
/// equal the input `e_n`, tabulated in `x = k_n dt^2 / m_eff` (built by
/// `crate::dem::calibration::calibrate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingTable {
    /// `k_n dt^2`, kg.
    pub k_dt2: f64,
    /// Nodes per unit of `x` (node `i` at `x = i / inv_dx`).
    pub inv_dx: f64,
    /// The factor at each node; the first (`x = 0`) is 1.
    pub factor: [f64; DAMPING_NODES],
}

impl DampingTable {
    /// The factor for effective mass `m_eff` (kg): linear between nodes,
    /// the last node's beyond the table.
    #[inline(always)]
    pub fn factor(&self, m_eff: f64) -> f64 {
        let s = (self.k_dt2 / m_eff * self.inv_dx).min((DAMPING_NODES - 1) as f64);
        let i = (s as usize).min(DAMPING_NODES - 2);
        let w = s - i as f64;
        self.factor[i] + w * (self.factor[i + 1] - self.factor[i])
    }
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

/// The linear law with its normal damping calibrated to the DEM step
/// (`crate::dem::calibration`): `eta_n` times the table's factor at the
/// contact's effective mass. A type of its own, so that the uncalibrated
/// law's kernels are not touched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibratedLinear {
    pub law: LinearSpringDashpot,
    pub table: DampingTable,
    /// The effective mass (kg) whose calibrated `c_n` is `c_n_fast`: the
    /// case's lightest contact, in a one-size bed nearly every contact.
    pub m_fast: f64,
    /// `c_n` times the table's factor at `m_fast`.
    pub c_n_fast: f64,
}

impl ContactLaw for CalibratedLinear {
    #[inline(always)]
    fn coefficients(&self, _delta: f64, _r_eff: f64, m_eff: f64) -> Coefficients {
        let sm = m_eff.sqrt();
        let c_n = if m_eff == self.m_fast {
            self.c_n_fast
        } else {
            self.law.c_n * self.table.factor(m_eff)
        };
        Coefficients {
            k_n: self.law.k_n,
            eta_n: c_n * sm,
            k_t: self.law.k_t,
            eta_t: self.law.c_t * sm,
        }
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        self.law.mu
    }

    fn contact_time(&self, m_eff: f64, r_eff: f64, v: f64) -> f64 {
        self.law.contact_time(m_eff, r_eff, v)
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
