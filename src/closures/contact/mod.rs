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
pub use linear_spring_dashpot::{CalibratedLinear, DampingTable, LinearSpringDashpot, DAMPING_NODES};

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

/// Stiffness and damping of one contact at its current overlap: the law is
/// `F_n = -k_n delta n - eta_n v_n`, `F_t = -k_t delta_t - eta_t v_t`
/// (Coulomb-limited, see [`tangential_sq`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// Normal stiffness, N/m.
    pub k_n: f64,
    /// Normal damping, kg/s.
    pub eta_n: f64,
    /// Tangential stiffness, N/m.
    pub k_t: f64,
    /// Tangential damping, kg/s.
    pub eta_t: f64,
}

/// A contact law: coefficients from a small parameter set, force from kinematics.
///
/// A law gives its [`Coefficients`] for an overlap, effective radius and
/// effective mass, and its friction coefficient; [`ContactLaw::force`] is the
/// one force rule shared by all laws (the DEM kernels inline the same rule in
/// scalar form, see `dem::contacts`).
pub trait ContactLaw: Copy + Send + Sync {
    /// Coefficients at overlap `delta` (m) for effective radius `r_eff` (m)
    /// and effective mass `m_eff` (kg).
    fn coefficients(&self, delta: f64, r_eff: f64, m_eff: f64) -> Coefficients;
    /// Friction coefficient.
    fn friction(&self) -> f64;
    /// Force on a; updates the tangential displacement `delta_t` in place (m).
    #[inline(always)]
    fn force(&self, input: &ContactInput, delta_t: &mut Vec3) -> ContactOutput {
        let c = self.coefficients(input.delta, input.r_eff, input.m_eff);
        let f_n = -c.k_n * input.delta * input.n - c.eta_n * input.v_n;
        let f_t = tangential_sq(
            c.k_t,
            c.eta_t,
            self.friction(),
            f_n.norm_squared(),
            &input.n,
            &input.v_t,
            input.dt,
            input.rule,
            delta_t,
        );
        ContactOutput { force: f_n + f_t, f_t }
    }
    /// Contact duration for a head-on impact at speed `v_impact` (m/s) with
    /// effective mass `m_eff` and radius `r_eff`, s.
    fn contact_time(&self, m_eff: f64, r_eff: f64, v_impact: f64) -> f64;
}

/// The tangential part shared by both laws: rotate the spring into the
/// tangent plane, add `v_t dt`, apply the Coulomb limit (see the module docs
/// and [`TangentialRule`]). From the squared normal force `f_n2` (N^2), unit
/// normal `n`, tangential velocity `v_t` and step `dt`; the Coulomb tests
/// compare squares, so a sticking contact takes no square root.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn tangential_sq(
    k_t: f64,
    eta_t: f64,
    mu: f64,
    f_n2: f64,
    n: &Vec3,
    v_t: &Vec3,
    dt: f64,
    rule: TangentialRule,
    delta_t: &mut Vec3,
) -> Vec3 {
    let mut d = V3::from(&*delta_t);
    let f = tangential_v3(k_t, eta_t, mu, f_n2, V3::from(n), V3::from(v_t), dt, rule, &mut d);
    *delta_t = d.into();
    f.into()
}

/// [`tangential_sq`] on [`V3`] (the DEM kernels call this one).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn tangential_v3(k_t: f64, eta_t: f64, mu: f64, f_n2: f64, n: V3, v_t: V3, dt: f64, rule: TangentialRule, delta_t: &mut V3) -> V3 {
    let limit2 = mu * mu * f_n2;
    if rule == TangentialRule::Liggghts {
        let mut d = *delta_t + v_t * dt;
        d -= n * n.dot(d);
        let spring = -k_t * d;
        let d2 = d.norm2();
        return if k_t * k_t * d2 > limit2 {
            let f_spring = k_t * d2.sqrt();
            let f = spring * (mu * f_n2.sqrt() / f_spring);
            *delta_t = if k_t > 0.0 { -f / k_t } else { V3::ZERO };
            f
        } else {
            *delta_t = d;
            spring - eta_t * v_t
        };
    }
    // Rotate the stored spring into the current tangent plane, keeping its length.
    let old2 = delta_t.norm2();
    let mut d = *delta_t - n * n.dot(*delta_t);
    let new2 = d.norm2();
    if new2 > 0.0 && new2 != old2 {
        d = d * (old2 / new2).sqrt();
    }
    d += v_t * dt;
    let trial = -k_t * d - eta_t * v_t;
    let t2 = trial.norm2();
    if t2 > limit2 {
        let t = trial / t2.sqrt();
        let f = (mu * f_n2.sqrt()) * t;
        *delta_t = if k_t > 0.0 { -f / k_t } else { V3::ZERO };
        f
    } else {
        *delta_t = d;
        trial
    }
}

/// A plain 3-vector of `f64` for the hot loops: the same arithmetic as
/// [`Vec3`] (component by component, `dot` and `norm2` summed x + y + z,
/// the same cross product), so results are bit-identical, in a form the
/// compiler keeps in registers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl V3 {
    pub const ZERO: V3 = V3 { x: 0.0, y: 0.0, z: 0.0 };

    #[inline(always)]
    pub fn new(x: f64, y: f64, z: f64) -> V3 {
        V3 { x, y, z }
    }

    #[inline(always)]
    pub fn dot(self, o: V3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    pub fn norm2(self) -> f64 {
        self.x * self.x + self.y * self.y + self.z * self.z
    }

    #[inline(always)]
    pub fn cross(self, b: V3) -> V3 {
        V3 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }

    #[inline(always)]
    pub fn is_zero(self) -> bool {
        self.x == 0.0 && self.y == 0.0 && self.z == 0.0
    }
}

impl From<&Vec3> for V3 {
    #[inline(always)]
    fn from(v: &Vec3) -> V3 {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3> for Vec3 {
    #[inline(always)]
    fn from(v: V3) -> Vec3 {
        Vec3::new(v.x, v.y, v.z)
    }
}

impl std::ops::Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl std::ops::Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl std::ops::Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl std::ops::Mul<f64> for V3 {
    type Output = V3;
    #[inline(always)]
    fn mul(self, s: f64) -> V3 {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
}

impl std::ops::Mul<V3> for f64 {
    type Output = V3;
    #[inline(always)]
    fn mul(self, v: V3) -> V3 {
        V3::new(self * v.x, self * v.y, self * v.z)
    }
}

impl std::ops::Div<f64> for V3 {
    type Output = V3;
    #[inline(always)]
    fn div(self, s: f64) -> V3 {
        V3::new(self.x / s, self.y / s, self.z / s)
    }
}

impl std::ops::AddAssign for V3 {
    #[inline(always)]
    fn add_assign(&mut self, o: V3) {
        *self = *self + o;
    }
}

impl std::ops::SubAssign for V3 {
    #[inline(always)]
    fn sub_assign(&mut self, o: V3) {
        *self = *self - o;
    }
}

/// `-2 ln(e) / sqrt(pi^2 + ln^2 e)`: the damping factor of a linear
/// oscillator with restitution `e` (dimensionless; 0 for e = 1).
pub fn damping_factor(e: f64) -> f64 {
    let l = e.ln();
    -2.0 * l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
}
