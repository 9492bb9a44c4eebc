//! The self-induced gas velocity of unresolved CFD–DEM, and its correction
//! (`coupling.self_induced_correction`, off by default).
//!
//! ## The error
//! A particle's drag force is deposited onto the gas over its kernel's
//! support and the gas velocity it sees is interpolated back with the same
//! weights. The gas therefore sees the particle's own force, spread over a
//! few cells, and answers it: at the particle the interpolated velocity is
//! the undisturbed one plus a *self-induced* part that moves with the
//! particle, so the particle sees less slip than it has, and a settling
//! particle falls too fast. The drag laws (Schiller–Naumann for one sphere)
//! are written for the undisturbed velocity. `stability/wp_kernel` measures
//! the error: at Re_t = 0.1 on cells of 3 d the centroid method settles
//! 37 % too fast, the default kernel (1.5 d) 30 %, and it falls only as the
//! inverse width of the filter (Balachandar, Liu & Lakhote 2019, J. Comput.
//! Phys. 376, 160; Evrard, Denner & van Wachem 2020, J. Comput. Phys. 421,
//! 109714; Ireland & Desjardins 2017, J. Comput. Phys. 338, 405).
//!
//! ## The estimate (choice, documented)
//! The disturbance is the gas solver's own answer to the deposited force:
//! the steady Stokes flow of the staggered (MAC) grid, forced on each
//! velocity component's control volumes with the particle's weights and
//! read back with the same weights. On an unbounded grid of cells `h_i`,
//! averaged over the particle's position in a cell, the velocity at the
//! particle along axis `e` per unit force there is the mobility
//! ```text
//! M_e = 1/mu \int_BZ d^3k / (2 pi)^3  (1 - s_e^2 / |s|^2) / |s|^2  prod_i A_i(k_i)
//! s_i = 2 sin(k_i h_i / 2) / h_i                       (the grid's difference operators)
//! A_i(k) = sum_j |delta_hat(q_j a)|^2 sinc^2(q_j h_i / 2),   q_j = k + 2 pi j / h_i
//! ```
//! over the Brillouin zone `|k_i| < pi / h_i`: `A_i` is the position average
//! of `|w_hat|^2` of the cell integrals of the kernel (Poisson summation; the
//! aliases `j`), `delta_hat(t) = 15 ((3 - t^2) sin t - 3 t cos t) / t^5` the
//! Deen et al. polynomial's transform ([`kernel_hat`]), and `A_i = 1` for
//! the centroid (one volume, any position). The centroid's mobility on
//! cubic cells is `(2/3) W / (mu h)` with Watson's lattice Green's function
//! `W = 0.252731`, so its self-induced fraction of a Stokes sphere's slip is
//! `2 pi W d / h`: 0.529 on cells of 3 d (the test below). Against the
//! Gaussian filter one might assume (variance `2 (a^2/7 + h^2/12)`), the
//! grid answers more strongly at its own scale: 0.53 against 0.33 for the
//! centroid, 0.34 against 0.27 for a = 1.5 d, the same within 1 % for
//! a = 6 d. Quadrature: the midpoint rule on 64 and 32 points per half
//! axis, extrapolated (the error is first order from the `1 / k^2` at the
//! origin), within 1e-3.
//!
//! At a finite slip the disturbance is an Oseen flow, weaker at the centre.
//! For a Gaussian force of width `s` (the one with the same Stokes mobility
//! along the slip, `M = 2 / (3 (2 pi)^{3/2} mu s)`) the factor is
//! ```text
//! Phi(Re_s) = \int_{-1}^{1} (1 - c^2) I(Re_s c) dc / ((4/3) sqrt(pi/2)),   I(b) = \int_0^inf q^2 e^{-q^2/2} / (q^2 + b^2) dq
//! ```
//! with `Re_s = rho |w| s / mu` (`w` the undisturbed slip): Phi(0) = 1, 0.95
//! at `Re_s = 0.1`, 0.67 at 1, 0.16 at 10, and `pi / ((4/3) sqrt(pi/2)) /
//! Re_s = 1.88 / Re_s` far out (the Oseen wake carries the disturbance
//! away), so the correction fades at the riser's `Re_p ~ 250`.
//!
//! ## The correction
//! With the undisturbed slip `w`, the particle sees `w (1 - x)`,
//! `x = K M_e Phi` (`M_e` along the slip, `K = 3 pi mu d eps F`), so the
//! drag on the seen slip is `K / (1 - x)`: the coupling's `K_p` is that
//! (the gas receives the same, so the exchange stays exactly conservative),
//! `Re_p` (for the drag law, the Sherwood number and the diagnostics) is the
//! undisturbed one, `Re_seen / (1 - x)`, found by a fixed-point iteration
//! of six rounds (x depends on Re only weakly). The stage stops with an
//! error where `x` exceeds [`MAX_RATIO`].
//!
//! ## Measured (`cfddem verify stability/wp_kernel`, 2026-12-21)
//! One glass sphere settling in a periodic column of 8 x 8 x 24 cells of
//! 3 d, the error of its settling velocity against the unbounded terminal
//! velocity (the column itself hinders settling by about 4 to 6 %;
//! Hasimoto's cubic array of the column's width gives 5.9 %):
//!
//! | mapping | Re_t = 0.1 | corrected (x) | Re_t = 3.1 | corrected (x) |
//! |---|---|---|---|---|
//! | centroid | +37.0 % | -7.1 % (0.527) | +31.9 % | +1.1 % (0.311) |
//! | kernel a = 1.5 d | +29.7 % | +1.3 % (0.332) | +14.1 % | -1.7 % (0.159) |
//! | kernel a = 3 d | +14.9 % | -3.8 % (0.208) | +11.0 % | +3.7 % (0.075) |
//! | kernel a = 6 d | +5.4 % | -4.2 % (0.105) | | |
//!
//! Without the Oseen factor (`Phi = 1`, a temporary build) Re_t = 0.1 gives
//! -8.9, -0.4, -5.5 and -5.8 %, and at Re_t = 3.1 the centroid's fixed
//! point runs away (x = 1.37) into the guard.
//!
//! The estimate for the riser's 0.85 mm beads on its cells (2.5 x 1.2 x
//! 2.5 mm, a = 1.5 d; the test `riser_beads_estimate`, not a run): a
//! Stokes fraction of 0.38 (0.34 across the thin y), but at the
//! terminal slip (4.87 m/s, Re = 248) x = 0.021 and a drag 3.4 % above the
//! uncorrected one, at 1 m/s (Re = 51) x = 0.041 and 6.4 %: the Oseen
//! wake carries most of the disturbance away there.
//!
//! ## Where it holds (stated)
//! A particle alone in its kernel's neighbourhood, far from walls (a no-slip
//! wall within a few `s` weakens the disturbance: the correction then
//! over-corrects), and the disturbance steady in the particle's frame (it
//! builds up over the viscous time `s^2 / nu` of the filter; a particle that
//! crosses its filter faster than that carries less of it). It is off by default because
//! the dense-suspension laws (Beetstra, Wen–Yu, Di Felice, Koch–Hill,
//! Gidaspow) are written for the volume-averaged gas velocity, which holds
//! the neighbours' disturbances and the particle's own: there the
//! correction does not apply. A run with it warns once where it acts at a
//! voidage below [`DILUTE_EPS`], and stops where `x` passes [`MAX_RATIO`].

use std::f64::consts::PI;

/// The largest self-induced fraction `x` of the slip the correction accepts
/// (a choice): the narrowest mapping `stability/wp_kernel` verifies it on,
/// the centroid on cells of 3 d, has `x = 0.53` (and settles within 7 %);
/// beyond 0.6 the drag would be raised more than 2.5 times on an estimate
/// no case has tested (a dense region, or cells much finer than the
/// particle's drag can spread over).
pub const MAX_RATIO: f64 = 0.6;

/// Below this voidage at a particle the correction warns (once per run):
/// a solid fraction of 0.1 puts neighbours within a few diameters, whose
/// disturbances the estimate of a lone particle leaves out (a choice).
pub const DILUTE_EPS: f64 = 0.9;

/// Rounds of the fixed-point iteration for the undisturbed slip.
pub const ROUNDS: usize = 6;

/// `2 / (3 (2 pi)^{3/2})`: the isotropic mobility is this over `mu s`.
fn iso_coef() -> f64 {
    2.0 / (3.0 * (2.0 * PI).powf(1.5))
}

/// `I(b) = int_0^inf q^2 exp(-q^2/2) / (q^2 + b^2) dq`, by Simpson's rule
/// on [0, 12] (the Gaussian is below 1e-31 beyond). For `b < 1` the
/// integrand turns over within `q ~ b`, finer than the rule's step: there
/// `I = sqrt(pi/2) - (pi/2) b - b^2 int_0^inf (exp(-q^2/2) - 1) / (q^2 + b^2) dq`,
/// whose integrand is flat near zero, with the tail beyond 12 in closed
/// form. (For larger `b` that form cancels: `I` falls as `sqrt(pi/2) / b^2`.)
fn oseen_i(b: f64) -> f64 {
    let root = (PI / 2.0).sqrt();
    if b == 0.0 {
        return root;
    }
    let (n, top) = (400usize, 12.0);
    let b2 = b * b;
    if b < 1.0 {
        let smooth = simpson(|q| ((-0.5 * q * q).exp() - 1.0) / (q * q + b2), 0.0, top, n);
        let tail = -(PI / 2.0 - (top / b).atan()) / b;
        root - PI / 2.0 * b - b2 * (smooth + tail)
    } else {
        simpson(|q| q * q * (-0.5 * q * q).exp() / (q * q + b2), 0.0, top, n)
    }
}

/// Composite Simpson's rule for `f` on `[lo, hi]` in `n` (even) steps.
fn simpson(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
    let h = (hi - lo) / n as f64;
    let mut s = f(lo) + f(hi);
    for i in 1..n {
        s += f(lo + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// `Phi(Re_s)` from its integral (see the module docs), in the variable
/// `ln c` (at large `Re_s` the weight sits at `c < 1 / Re_s`; below
/// `c = 1e-12` the integrand is negligible): Simpson's rule, 400 steps.
pub fn oseen_factor_exact(re_s: f64) -> f64 {
    let lo = (1e-12f64).ln();
    let half = simpson(
        |u| {
            let c = u.exp();
            (1.0 - c * c) * oseen_i(re_s * c) * c
        },
        lo,
        0.0,
        400,
    );
    // Symmetric in c: twice the half range.
    2.0 * half / (4.0 / 3.0 * (PI / 2.0).sqrt())
}

/// The Deen et al. kernel's Fourier transform at `t = q a`:
/// `15 ((3 - t^2) sin t - 3 t cos t) / t^5`; below t = 0.4, where that
/// cancels, its series (the kernel's moments `a^{2m} 15 / ((2m+1)(2m+3)(2m+5))`),
/// both within 1e-13 there.
pub fn kernel_hat(t: f64) -> f64 {
    let t2 = t * t;
    if t.abs() < 0.4 {
        return 1.0 + t2 * (-1.0 / 14.0 + t2 * (1.0 / 504.0 + t2 * (-1.0 / 33264.0 + t2 / 3459456.0)));
    }
    15.0 * ((3.0 - t2) * t.sin() - 3.0 * t * t.cos()) / (t2 * t2 * t)
}

/// The grid's mobility along each axis (m/(N s); see the module docs) for a
/// kernel of half-width `a` (m; `None`: centroid) on cells `h` (m): the
/// midpoint rule on `n` points per half axis.
pub fn grid_mobility_n(a: Option<f64>, h: [f64; 3], mu: f64, n: usize) -> [f64; 3] {
    let sinc = |x: f64| if x == 0.0 { 1.0 } else { x.sin() / x };
    // Per axis, at the midpoints of the positive half of the zone: the
    // position-averaged |w_hat|^2 and the difference operator's symbol.
    let axis = |hi: f64| -> Vec<(f64, f64)> {
        (0..n)
            .map(|q| {
                let k = (q as f64 + 0.5) / n as f64 * PI / hi;
                let amp = match a {
                    None => 1.0,
                    Some(a) => (-4i32..=4)
                        .map(|j| {
                            let qj = k + 2.0 * PI * j as f64 / hi;
                            (kernel_hat(qj * a) * sinc(qj * hi / 2.0)).powi(2)
                        })
                        .sum(),
                };
                let s = 2.0 * (k * hi / 2.0).sin() / hi;
                (amp, s * s)
            })
            .collect()
    };
    let ax = [axis(h[0]), axis(h[1]), axis(h[2])];
    let mut m = [0.0; 3];
    for x in &ax[0] {
        for y in &ax[1] {
            for z in &ax[2] {
                let s2 = x.1 + y.1 + z.1;
                let amp = x.0 * y.0 * z.0 / (s2 * s2);
                m[0] += amp * (s2 - x.1);
                m[1] += amp * (s2 - y.1);
                m[2] += amp * (s2 - z.1);
            }
        }
    }
    let dk: f64 = h.iter().map(|hi| PI / hi / n as f64).product();
    m.map(|v| v * 8.0 * dk / (8.0 * PI.powi(3) * mu))
}

/// [`grid_mobility_n`] at 64 and 32 points, extrapolated to zero spacing.
pub fn grid_mobility(a: Option<f64>, h: [f64; 3], mu: f64) -> [f64; 3] {
    let (fine, coarse) = (grid_mobility_n(a, h, mu, 64), grid_mobility_n(a, h, mu, 32));
    std::array::from_fn(|e| 2.0 * fine[e] - coarse[e])
}

/// Table of `Phi` on `log10 Re_s` from [`LOG_LO`] to [`LOG_HI`], built once
/// per process (about 0.15 s).
const LOG_LO: f64 = -3.0;
const LOG_HI: f64 = 4.0;
const TABLE: usize = 71;
static PHI: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();

/// The kernel half-widths of the mobility table: `A0 RATIO^k` (m), `k` an
/// integer (1 % steps: linear interpolation between them is within 3e-5 of
/// the quadrature, the mobility falling about as `1 / a`).
const A0: f64 = 1e-9;
const RATIO: f64 = 1.01;

/// The correction's state: the case's kernel and grid, and the grid's
/// mobility as a function of the kernel's half-width (a table over the
/// half-widths of the particles seen, extended as new sizes come in: a
/// size distribution costs one quadrature, about a millisecond, per 1 %
/// of its range; the centroid's mobility does not depend on the size).
#[derive(Debug, Clone)]
pub struct SelfInduced {
    /// Kernel half-width in diameters (`None`: centroid).
    half_width_diameters: Option<f64>,
    /// Cell sizes, m.
    h: [f64; 3],
    /// Gas viscosity (Pa s) and density (kg/m^3).
    mu: f64,
    rho: f64,
    /// `Phi` at the table's points.
    phi: &'static [f64],
    /// The index `k` of `table[0]`, and the mobility along each axis
    /// (m/(N s)) at the half-widths `A0 RATIO^k`, `k_lo..k_lo + len`
    /// (the centroid: one entry).
    k_lo: i64,
    table: Vec<[f64; 3]>,
}

impl SelfInduced {
    pub fn new(half_width_diameters: Option<f64>, h: [f64; 3], mu: f64, rho: f64) -> Self {
        let phi = PHI.get_or_init(|| {
            (0..TABLE)
                .map(|i| oseen_factor_exact(10f64.powf(LOG_LO + (LOG_HI - LOG_LO) * i as f64 / (TABLE - 1) as f64)))
                .collect()
        });
        Self {
            half_width_diameters,
            h,
            mu,
            rho,
            phi,
            k_lo: 0,
            table: Vec::new(),
        }
    }

    /// The table position of the kernel half-width `a` (m): `(k, fraction)`.
    #[inline]
    fn position(a: f64) -> (i64, f64) {
        let t = (a / A0).ln() / RATIO.ln();
        let k = t.floor();
        (k as i64, t - k)
    }

    /// `Phi(Re_s)`: linear in `log10 Re_s` between the table's points, 1
    /// below it, and `Phi(Re_max) Re_max / Re_s` above (the Oseen far
    /// wake's decay, 1.88 / Re_s).
    pub fn oseen_factor(&self, re_s: f64) -> f64 {
        // (NaN, too, gives 1.)
        if re_s.is_nan() || re_s <= 10f64.powf(LOG_LO) {
            return 1.0;
        }
        let t = (re_s.log10() - LOG_LO) / (LOG_HI - LOG_LO) * (TABLE - 1) as f64;
        if t >= (TABLE - 1) as f64 {
            return self.phi[TABLE - 1] * 10f64.powf(LOG_HI) / re_s;
        }
        let i = t.floor() as usize;
        let f = t - i as f64;
        self.phi[i] * (1.0 - f) + self.phi[i + 1] * f
    }

    /// Make sure the table covers every radius of `radii` (m).
    pub fn prepare(&mut self, radii: &[f64]) {
        let Some(w) = self.half_width_diameters else {
            if self.table.is_empty() {
                self.table.push(grid_mobility(None, self.h, self.mu));
            }
            return;
        };
        let (lo, hi) = radii.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &r| (l.min(r), h.max(r)));
        if radii.is_empty() {
            return;
        }
        let (k0, _) = Self::position(w * 2.0 * lo);
        let (k1, _) = Self::position(w * 2.0 * hi);
        // Entries k0 ..= k1 + 1 (the upper neighbour of the largest).
        let entry = |k: i64| grid_mobility(Some(A0 * RATIO.powi(k as i32)), self.h, self.mu);
        if self.table.is_empty() {
            self.k_lo = k0;
            self.table = (k0..=k1 + 1).map(entry).collect();
            return;
        }
        if k0 < self.k_lo {
            let mut front: Vec<[f64; 3]> = (k0..self.k_lo).map(entry).collect();
            front.append(&mut self.table);
            self.table = front;
            self.k_lo = k0;
        }
        let end = self.k_lo + self.table.len() as i64;
        for k in end..=k1 + 1 {
            let m = entry(k);
            self.table.push(m);
        }
    }

    /// The mobility along each axis of a particle of radius `r` (m), m/(N s),
    /// interpolated in the table; [`SelfInduced::prepare`] must have seen
    /// the radius.
    #[inline]
    pub fn mobility(&self, r: f64) -> [f64; 3] {
        let Some(w) = self.half_width_diameters else {
            return self.table[0];
        };
        let (k, f) = Self::position(w * 2.0 * r);
        let i = usize::try_from(k - self.k_lo).expect("SelfInduced::prepare saw every radius");
        let (a, b) = (self.table[i], self.table[i + 1]);
        std::array::from_fn(|e| a[e] * (1.0 - f) + b[e] * f)
    }

    /// The self-induced fraction of the Stokes slip for a radius `r` (m)
    /// along axis `e`: `3 pi mu d M_e` (`x` at `eps F = 1`, zero slip).
    pub fn stokes_ratio(&self, r: f64, e: usize) -> f64 {
        3.0 * PI * self.mu * 2.0 * r * self.mobility(r)[e]
    }

    /// The largest [`SelfInduced::stokes_ratio`] over the radii `radii` (m;
    /// the table must cover them) and the axes, with the radius that has
    /// it; `(0, 0)` without radii.
    pub fn largest_stokes_ratio(&self, radii: &[f64]) -> (f64, f64) {
        radii.iter().fold((0.0, 0.0), |best, &r| {
            let x = (0..3).map(|e| self.stokes_ratio(r, e)).fold(0.0, f64::max);
            if x > best.0 {
                (x, r)
            } else {
                best
            }
        })
    }

    /// The correction of one particle: its seen slip `w` (m/s), `Re_seen`,
    /// `eps`, diameter `d` (m), mobility `m` and drag law `f(Re)`. Returns
    /// (`K_p` on the seen slip, kg/s; the undisturbed `Re`; the law's `F`
    /// there; `x`).
    pub fn correct(&self, w: [f64; 3], re_seen: f64, eps: f64, d: f64, m: [f64; 3], f: impl Fn(f64) -> f64) -> (f64, f64, f64, f64) {
        let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
        let k_of = |f: f64| 3.0 * PI * self.mu * d * eps * f;
        if w2 == 0.0 {
            let f0 = f(re_seen);
            return (k_of(f0), re_seen, f0, 0.0);
        }
        let wn = w2.sqrt();
        // The mobility along the slip (the diagonal tensor's quadratic form).
        let me = (m[0] * w[0] * w[0] + m[1] * w[1] * w[1] + m[2] * w[2] * w[2]) / w2;
        let s = iso_coef() / (self.mu * me);
        // (`fv` and `x` are set by the rounds.)
        let (mut g, mut fv, mut x) = (1.0, 0.0, 0.0);
        for _ in 0..ROUNDS {
            fv = f(re_seen * g);
            let re_s = self.rho * wn * g * s / self.mu;
            x = k_of(fv) * me * self.oseen_factor(re_s);
            g = 1.0 / (1.0 - x.min(MAX_RATIO));
        }
        (k_of(fv) * g, re_seen * g, fv, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The centroid on cubic cells: `(2/3) W / (mu h)` per axis, with
    /// Watson's simple-cubic lattice Green's function at the origin.
    #[test]
    fn centroid_mobility_is_the_lattice_green_function() {
        let (mu, h) = (1.8e-5, 1e-4);
        let w = 0.252_731_009_858_663;
        for m in grid_mobility(None, [h; 3], mu) {
            let exact = 2.0 / 3.0 * w / (mu * h);
            assert!((m / exact - 1.0).abs() < 1e-3, "{m} vs {exact}");
        }
    }

    /// A kernel wide against the cells: the grid barely matters, and the
    /// mobility approaches that of the continuous Gaussian of the two
    /// filters (`2 (a^2/7 + h^2/12)` per axis), `2 / (3 (2 pi)^{3/2} mu s)`.
    /// On cells twice as long along z the mobility along z is the larger
    /// (the force spreads less across it) and both fall.
    #[test]
    fn wide_kernel_mobility_tends_to_the_gaussian() {
        let (mu, h): (f64, f64) = (1.8e-5, 1e-4);
        let a = 3.0 * h;
        let s = (2.0 * (a * a / 7.0 + h * h / 12.0)).sqrt();
        let gauss = iso_coef() / (mu * s);
        let m = grid_mobility(Some(a), [h; 3], mu);
        assert!((m[0] / gauss - 1.0).abs() < 0.01, "{} vs {gauss}", m[0]);
        let long = grid_mobility(Some(a), [h, h, 2.0 * h], mu);
        assert!((long[0] - long[1]).abs() < 1e-9 * long[0]);
        assert!(long[2] > long[0] && long[0] < m[0], "{long:?} against {m:?}");
    }

    /// The kernel's transform: its series and closed form meet at t = 0.4,
    /// the variance `a^2 / 7` (`1 - t^2 / 14`), and zero at large t.
    #[test]
    fn kernel_transform() {
        let (below, above) = (kernel_hat(0.4 - 1e-12), kernel_hat(0.4 + 1e-12));
        assert!((below - above).abs() < 1e-12, "{below} vs {above}");
        assert!((kernel_hat(1e-3) - (1.0 - 1e-6 / 14.0)).abs() < 1e-14);
        // By quadrature of the kernel itself at t = 2.
        let n = 20000;
        let q: f64 = (0..n)
            .map(|i| {
                let x = -1.0 + (i as f64 + 0.5) * 2.0 / n as f64;
                15.0 / 16.0 * (1.0 - x * x).powi(2) * (2.0 * x).cos() * 2.0 / n as f64
            })
            .sum();
        assert!((kernel_hat(2.0) - q).abs() < 1e-8, "{} vs {q}", kernel_hat(2.0));
        assert!(kernel_hat(200.0).abs() < 1e-5);
    }

    /// The table: within 1e-4 of the quadrature between its points, for
    /// radii added below and above the first range, and the centroid's
    /// one entry for any size.
    #[test]
    fn mobility_table_follows_the_quadrature() {
        let (mu, h) = (1.8e-5, [1e-4, 1e-4, 2e-4]);
        let mut si = SelfInduced::new(Some(1.5), h, mu, 1.2);
        si.prepare(&[2.0e-5, 2.1e-5]);
        si.prepare(&[1.5e-5]);
        si.prepare(&[3.3e-5, 1.7e-5]);
        for r in [1.5e-5, 1.63e-5, 2.0e-5, 2.77e-5, 3.3e-5] {
            let m = si.mobility(r);
            let exact = grid_mobility(Some(1.5 * 2.0 * r), h, mu);
            for e in 0..3 {
                assert!((m[e] / exact[e] - 1.0).abs() < 1e-4, "r {r}: {} vs {}", m[e], exact[e]);
            }
        }
        let mut c = SelfInduced::new(None, h, mu, 1.2);
        c.prepare(&[1e-5, 5e-5]);
        assert_eq!(c.mobility(1e-5), c.mobility(3e-5));
    }

    /// The figures the module docs and the README give for the riser's
    /// 0.85 mm beads on its cells (a = 1.5 d, Schiller–Naumann's `F` of a
    /// lone sphere): the Stokes fraction, and `x` with the drag's rise at
    /// the terminal slip and at 1 m/s
    /// (`cargo test --release riser_beads -- --nocapture` prints them).
    #[test]
    fn riser_beads_estimate() {
        let (mu, rho, d) = (2e-5, 1.2, 0.85e-3);
        let h = [0.07 / 28.0, 0.006 / 5.0, 1.57 / 628.0];
        let mut si = SelfInduced::new(Some(1.5), h, mu, rho);
        si.prepare(&[d / 2.0]);
        let m = si.mobility(d / 2.0);
        let stokes = [0, 1, 2].map(|e| si.stokes_ratio(d / 2.0, e));
        println!("Stokes fraction along x, y, z: {stokes:.4?}");
        assert!((stokes[0] - 0.379).abs() < 5e-4 && (stokes[1] - 0.344).abs() < 5e-4);
        let sn = |r: f64| 1.0 + 0.15 * r.powf(0.687);
        for (w, x_expect, rise_expect) in [(4.868, 0.0206, 0.0338), (1.0, 0.0411, 0.0639)] {
            let re = rho * w * d / mu;
            let (k, _, _, x) = si.correct([0.0, 0.0, w], re, 1.0, d, m, sn);
            let rise = k / (3.0 * PI * mu * d * sn(re)) - 1.0;
            println!("slip {w} m/s, Re {re:.1}: x = {x:.4}, drag {:+.2} %", 100.0 * rise);
            assert!((x - x_expect).abs() < 5e-4 && (rise - rise_expect).abs() < 5e-4, "{x} {rise}");
        }
    }

    /// `Phi(0) = 1`, it falls monotonically with `Re_s`, as about
    /// `C / Re_s` far out; the table follows the integral.
    #[test]
    fn oseen_factor_limits() {
        assert!((oseen_factor_exact(0.0) - 1.0).abs() < 1e-5, "{}", oseen_factor_exact(0.0));
        let si = SelfInduced::new(Some(1.5), [1e-3; 3], 2e-5, 1.2);
        let mut prev = 1.0 + 1e-12;
        for i in 0..60 {
            let re = 10f64.powf(-3.0 + i as f64 * 0.1);
            let p = si.oseen_factor(re);
            assert!(p <= prev && p > 0.0, "Phi({re}) = {p} after {prev}");
            prev = p;
            let exact = oseen_factor_exact(re);
            assert!((p - exact).abs() < 2e-3, "table {p} vs {exact} at {re}");
        }
        // Far out: pi / ((4/3) sqrt(pi/2)) / Re_s (the integral of I is pi/2).
        let c = PI / (4.0 / 3.0 * (PI / 2.0).sqrt());
        assert!((oseen_factor_exact(1e4) * 1e4 / c - 1.0).abs() < 0.01);
        // Beyond the table: the same decay.
        let far = si.oseen_factor(1e5);
        assert!((far / oseen_factor_exact(1e5) - 1.0).abs() < 0.03);
    }

    /// The corrected drag on the seen slip gives the force of the
    /// undisturbed slip: with `x` fixed by a Stokes law (`F = 1`), `K / (1 - x)`,
    /// and zero slip leaves the law alone.
    #[test]
    fn correction_recovers_the_undisturbed_force() {
        let (mu, rho, d) = (1.8e-5, 1.2, 3e-5);
        let mut si = SelfInduced::new(Some(1.5), [3.0 * d; 3], mu, rho);
        si.prepare(&[d / 2.0]);
        let m = si.mobility(d / 2.0);
        let w = [0.0, 0.0, 1e-3];
        let (k, re, f, x) = si.correct(w, 1e-4, 1.0, d, m, |_| 1.0);
        let k0 = 3.0 * PI * mu * d;
        let x0 = k0 * m[2] * si.oseen_factor(rho * 1e-3 / (1.0 - x) * iso_coef() / (mu * m[2]) / mu);
        assert!((x - x0).abs() < 1e-9, "{x} vs {x0}");
        assert!((k / (k0 / (1.0 - x)) - 1.0).abs() < 1e-12);
        assert!((re / (1e-4 / (1.0 - x)) - 1.0).abs() < 1e-12 && f == 1.0);
        // The seen slip times K is the undisturbed slip times the law's K.
        let w_und = 1e-3 / (1.0 - x);
        assert!((k * 1e-3 - k0 * w_und).abs() < 1e-12 * k0 * w_und);
        // The Stokes ratio is 3 pi mu d M.
        assert!((si.stokes_ratio(d / 2.0, 0) / (3.0 * PI * mu * d * m[0]) - 1.0).abs() < 1e-14);
        assert_eq!(si.correct([0.0; 3], 0.0, 1.0, d, m, |_| 2.0).3, 0.0);
    }
}
