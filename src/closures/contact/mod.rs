//! Soft-sphere contact laws (MODEL.md section 6).
//!
//! A law turns the kinematics of one contact ([`ContactInput`]: overlap,
//! normal, relative velocities, effective mass and radius, the stored
//! tangential displacement) into a force ([`ContactOutput`]). Laws are pure:
//! they never see particles or walls; `dem::contacts` gathers the input and
//! scatters the output.
//!
//! Conventions: `n` is the unit normal from particle a to b (for a wall: from
//! the particle into the wall), `delta > 0` the overlap (m), `v_ab` the
//! velocity of a's contact point relative to b's (m/s). The returned force
//! acts on a; b receives its negative. Forces in N.
//!
//! Choices (documented here, as MODEL.md asks):
//! - No clipping of an attractive normal force at the end of a contact: the
//!   linear law then reproduces `e_n` exactly (as LIGGGHTS does).
//! - The Coulomb limit is `mu |F_n|`, with `F_n` including its damping part.
//! - The tangential spring is rotated into the current tangent plane each step
//!   with its length kept; when sliding, the force is `-mu |F_n| t` with `t`
//!   the direction of the trial force `-k_t delta_t - eta_t v_t` (the slip
//!   direction `v_t/|v_t|` of MODEL.md when the spring is relaxed), and the
//!   spring is truncated so that `k_t delta_t` alone equals the Coulomb limit
//!   along `t` (`delta_t = -mu |F_n| t / k_t`). This rule keeps the force
//!   continuous at the stick–slip transition.

use nalgebra::Vector3;

pub mod hertz_mindlin;
pub mod linear_spring_dashpot;

pub use hertz_mindlin::HertzMindlin;
pub use linear_spring_dashpot::LinearSpringDashpot;

/// A 3-vector, m or m/s or N by context.
pub type Vec3 = Vector3<f64>;

/// Kinematics of one contact.
#[derive(Debug, Clone, Copy)]
pub struct ContactInput {
    /// Overlap, m (positive in contact).
    pub delta: f64,
    /// Unit normal from a to b.
    pub n: Vec3,
    /// Normal part of the contact-point relative velocity `(v_ab . n) n`, m/s.
    pub v_n: Vec3,
    /// Tangential part, m/s.
    pub v_t: Vec3,
    /// Effective mass `(1/m_a + 1/m_b)^-1`, kg.
    pub m_eff: f64,
    /// Effective radius `(1/R_a + 1/R_b)^-1` (R_a for a wall), m.
    pub r_eff: f64,
    /// Time step, s (the tangential spring integrates `v_t dt`).
    pub dt: f64,
    /// The tangential update rule.
    pub rule: TangentialRule,
}

/// How the tangential spring is updated and limited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TangentialRule {
    /// cfddem's rule (module docs): rotate keeping the length, then add
    /// `v_t dt`; Coulomb test on spring plus dashpot; when sliding the force
    /// is `mu |F_n|` along the trial force.
    Spec,
    /// LIGGGHTS 3.8 `tangential history`: add `v_t dt`, then project onto the
    /// tangent plane (no rescaling); Coulomb test on the spring alone; when
    /// sliding the spring force is scaled to `mu |F_n|` and no dashpot is
    /// added; when sticking the dashpot is added after the test.
    Liggghts,
}

/// Force of one contact on particle a.
#[derive(Debug, Clone, Copy)]
pub struct ContactOutput {
    /// Total force on a (normal + tangential), N.
    pub force: Vec3,
    /// Tangential part alone, N (torques are `R n x F_t`).
    pub f_t: Vec3,
}

/// A contact law: coefficients from a small parameter set, force from kinematics.
pub trait ContactLaw: Copy + Send + Sync {
    /// Force on a; updates the tangential displacement `delta_t` in place (m).
    fn force(&self, input: &ContactInput, delta_t: &mut Vec3) -> ContactOutput;
    /// Contact duration for a head-on impact at speed `v_impact` (m/s) with
    /// effective mass `m_eff` and radius `r_eff`, s.
    fn contact_time(&self, m_eff: f64, r_eff: f64, v_impact: f64) -> f64;
}

/// The tangential part shared by both laws: rotate the spring into the tangent
/// plane, add `v_t dt`, apply the Coulomb limit (see the module docs).
#[inline(always)]
pub(crate) fn tangential(k_t: f64, eta_t: f64, mu: f64, f_n_mag: f64, input: &ContactInput, delta_t: &mut Vec3) -> Vec3 {
    let n = input.n;
    if input.rule == TangentialRule::Liggghts {
        let mut d = *delta_t + input.v_t * input.dt;
        d -= n * n.dot(&d);
        let spring = -k_t * d;
        let f_spring = k_t * d.norm();
        let limit = mu * f_n_mag;
        return if f_spring > limit {
            let f = spring * (limit / f_spring);
            *delta_t = if k_t > 0.0 { -f / k_t } else { Vec3::zeros() };
            f
        } else {
            *delta_t = d;
            spring - eta_t * input.v_t
        };
    }
    // Rotate the stored spring into the current tangent plane, keeping its length.
    let old2 = delta_t.norm_squared();
    let mut d = *delta_t - n * n.dot(delta_t);
    let new2 = d.norm_squared();
    if new2 > 0.0 && new2 != old2 {
        d *= (old2 / new2).sqrt();
    }
    d += input.v_t * input.dt;
    let trial = -k_t * d - eta_t * input.v_t;
    let limit = mu * f_n_mag;
    let t2 = trial.norm_squared();
    if t2 > limit * limit {
        let t = trial / t2.sqrt();
        let f = limit * t;
        *delta_t = if k_t > 0.0 { -f / k_t } else { Vec3::zeros() };
        f
    } else {
        *delta_t = d;
        trial
    }
}

/// `-2 ln(e) / sqrt(pi^2 + ln^2 e)`: the damping factor of a linear
/// oscillator with restitution `e` (dimensionless; 0 for e = 1).
pub fn damping_factor(e: f64) -> f64 {
    let l = e.ln();
    -2.0 * l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
}
