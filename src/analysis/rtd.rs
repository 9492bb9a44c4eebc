//! Axial dispersion from a tracer pulse (ANALYSES.md 3).
//!
//! The outlet signal `C(t)` (any unit: it is normalised) is sampled at times
//! `t` (s) measured from the start of the inlet pulse. `E(t) = C / int C dt`,
//! `t_m = int t E dt`, `sigma^2 = int (t - t_m)^2 E dt`.
//!
//! Choices:
//! - Integrals are trapezoid rules over the samples as given (non-uniform
//!   spacing allowed), the same rule as for every other profile integral in
//!   [`super`].
//! - A pulse of finite width `w` (s) is a box input. The outlet signal is the
//!   vessel's impulse response convolved with the box, and the moments of a
//!   convolution add: the box contributes mean `w/2` and variance `w^2/12`.
//!   [`moments_pulse`] subtracts both, so it returns the impulse-response
//!   moments exactly (for a box input), not only the `w/2` shift.
//! - Two conversions to `D_ax` (m^2/s): [`d_ax_small`] is the small-dispersion
//!   (large Peclet) formula of ANALYSES.md 3, `D_ax = U L sigma^2 / (2 t_m^2
//!   eps_bed)`; [`d_ax_closed`] inverts the exact closed-closed (Danckwerts)
//!   variance `sigma_theta^2 = 2/Pe - (2/Pe^2)(1 - exp(-Pe))` and returns
//!   `D_ax = (U / eps_bed) L / Pe`, with the interstitial velocity
//!   `U / eps_bed` (the gas velocity the dispersion model convects with).
//!   The two agree to a relative `1/Pe`.
//! - [`closed_vessel_e`] is the exact closed-closed response, used to verify
//!   the chain on data whose answer is known; see its docs for how it is
//!   evaluated.

use serde::Serialize;

/// Moments of a residence-time distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rtd {
    /// `int C dt`, in the unit of `C` times s.
    pub area: f64,
    /// Mean residence time, s.
    pub t_m: f64,
    /// Variance, s^2.
    pub sigma2: f64,
}

fn trapz(t: &[f64], f: impl Fn(usize) -> f64) -> f64 {
    (1..t.len()).map(|i| 0.5 * (f(i) + f(i - 1)) * (t[i] - t[i - 1])).sum()
}

/// Moments of the outlet signal `c` sampled at times `t` (s, from the pulse
/// start, non-decreasing), by the trapezoid rule.
///
/// `None` with fewer than 2 samples, unequal lengths, non-finite or decreasing
/// `t`, or an area that is not positive and finite (no tracer arrived).
pub fn moments(t: &[f64], c: &[f64]) -> Option<Rtd> {
    if t.len() < 2 || t.len() != c.len() || t.iter().any(|v| !v.is_finite()) || t.windows(2).any(|p| p[1] < p[0]) {
        return None;
    }
    let area = trapz(t, |i| c[i]);
    if !(area.is_finite() && area > 0.0) {
        return None;
    }
    let t_m = trapz(t, |i| t[i] * c[i]) / area;
    let sigma2 = trapz(t, |i| (t[i] - t_m).powi(2) * c[i]) / area;
    Some(Rtd { area, t_m, sigma2 })
}

/// [`moments`] of the response to a box pulse of width `pulse_width` (s)
/// starting at `t = 0`, corrected to the impulse response: `t_m - w/2`,
/// `sigma^2 - w^2/12` (module docs). The corrected variance can come out
/// slightly negative for a nearly dispersion-free signal with noise; it is
/// returned as computed (then [`pe_closed`] gives `None`).
pub fn moments_pulse(t: &[f64], c: &[f64], pulse_width: f64) -> Option<Rtd> {
    let m = moments(t, c)?;
    Some(Rtd {
        area: m.area,
        t_m: m.t_m - 0.5 * pulse_width,
        sigma2: m.sigma2 - pulse_width * pulse_width / 12.0,
    })
}

/// Small-dispersion axial dispersion coefficient, m^2/s:
/// `D_ax = U L sigma^2 / (2 t_m^2 eps_bed)`, `u` superficial (m/s), `l` (m).
pub fn d_ax_small(u: f64, l: f64, rtd: &Rtd, eps_bed: f64) -> f64 {
    u * l * rtd.sigma2 / (2.0 * rtd.t_m * rtd.t_m * eps_bed)
}

/// `sigma_theta^2(Pe) = 2/Pe - (2/Pe^2)(1 - exp(-Pe))`, decreasing from 1
/// (`Pe -> 0`) to 0, and its derivative in `Pe`. A Taylor series below
/// `Pe = 1`, where the closed form cancels.
fn closed_variance(pe: f64) -> (f64, f64) {
    if pe < 1.0 {
        // 2 sum_k (-Pe)^k / (k+2)!; 25 terms leave < 1e-25 at Pe = 1.
        let (mut g, mut dg) = (0.0, 0.0);
        let mut fact = 2.0; // (k+2)!
        for k in 0..25 {
            let kf = k as f64;
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            g += 2.0 * sign * pe.powi(k) / fact;
            if k > 0 {
                dg += 2.0 * sign * kf * pe.powi(k - 1) / fact;
            }
            fact *= kf + 3.0;
        }
        (g, dg)
    } else {
        let e = (-pe).exp();
        let om = -(-pe).exp_m1();
        let g = 2.0 / pe - 2.0 * om / (pe * pe);
        let dg = -2.0 / (pe * pe) + 4.0 * om / pe.powi(3) - 2.0 * e / (pe * pe);
        (g, dg)
    }
}

/// Peclet number `Pe = u L / D_ax` of the closed-closed dispersion model whose
/// dimensionless variance is `sigma2_theta = sigma^2 / t_m^2`.
///
/// Newton's method inside a bracket `[1e-8, 1e12]` that shrinks with every
/// step, falling back to geometric bisection when a Newton step leaves the
/// bracket. `None` when `sigma2_theta` is not inside `(g(1e12), g(1e-8))`,
/// `g` the variance above: 1 (and above) is the well-mixed limit, 0 (and
/// below) plug flow; neither has a finite positive `Pe`.
pub fn pe_closed(sigma2_theta: f64) -> Option<f64> {
    let s = sigma2_theta;
    let (mut lo, mut hi) = (1e-8, 1e12);
    if !(s < closed_variance(lo).0 && s > closed_variance(hi).0) {
        return None;
    }
    // Start from the large-Pe inversion, clamped into the bracket.
    let mut pe = (2.0 / s).clamp(lo, hi);
    for _ in 0..200 {
        let (g, dg) = closed_variance(pe);
        let f = g - s;
        if f == 0.0 {
            return Some(pe);
        }
        // g decreases: f > 0 means Pe is too small.
        if f > 0.0 {
            lo = pe;
        } else {
            hi = pe;
        }
        let newton = pe - f / dg;
        let next = if newton > lo && newton < hi { newton } else { (lo * hi).sqrt() };
        if (next - pe).abs() <= 1e-15 * pe || hi - lo <= 1e-15 * hi {
            return Some(next);
        }
        pe = next;
    }
    Some(pe)
}

/// Axial dispersion coefficient from the closed-closed model, m^2/s:
/// `D_ax = (U / eps_bed) L / Pe`, `Pe` from [`pe_closed`] of
/// `sigma^2 / t_m^2`. `None` where [`pe_closed`] is.
pub fn d_ax_closed(u: f64, l: f64, rtd: &Rtd, eps_bed: f64) -> Option<f64> {
    let pe = pe_closed(rtd.sigma2 / (rtd.t_m * rtd.t_m))?;
    Some(u / eps_bed * l / pe)
}

/// `n`-th root (`n >= 1`) of `tan(mu) = 2 a mu / (mu^2 - a^2)`, `a = Pe/2`:
/// the unique root of `mu - 2 atan(a/mu) = (n-1) pi` in `((n-1) pi, n pi)`.
fn eigenvalue(a: f64, n: usize) -> f64 {
    let base = (n - 1) as f64 * std::f64::consts::PI;
    let (mut lo, mut hi) = (base, base + std::f64::consts::PI);
    let mut mu = base + 2.0 * (a / (base + 0.5 * std::f64::consts::PI)).atan();
    for _ in 0..100 {
        let g = mu - 2.0 * (a / mu).atan() - base;
        if g > 0.0 {
            hi = mu;
        } else {
            lo = mu;
        }
        let dg = 1.0 + 2.0 * a / (mu * mu + a * a);
        let mut next = mu - g / dg;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - mu).abs() <= 1e-16 * mu.max(1.0) {
            return next;
        }
        mu = next;
    }
    mu
}

/// The eigenfunction series of the closed-closed response, `a = Pe/2`.
fn e_series(theta: f64, a: f64) -> f64 {
    let mut sum = 0.0;
    for n in 1..=1_000_000usize {
        let mu = eigenvalue(a, n);
        let expo = a - 0.5 * a * theta - mu * mu * theta / (2.0 * a);
        let mag = 2.0 * mu * mu / (mu * mu + 2.0 * a + a * a) * expo.exp();
        sum += if n % 2 == 1 { mag } else { -mag };
        // |coefficient| <= 2 and the exponent falls with n: the rest of the
        // alternating tail is below the term dropped.
        if n > 1 && (2.0 * expo.exp() <= 1e-17 * sum.abs() || expo < -700.0) {
            break;
        }
    }
    sum
}

/// `erfcx(z) = exp(z^2) erfc(z)` for `z >= 2` by its continued fraction,
/// evaluated backwards with 100 levels (converged to round-off for `z >= 2`).
fn erfcx_large(z: f64) -> f64 {
    debug_assert!(z >= 2.0);
    let mut t = z;
    for k in (1..=100).rev() {
        t = z + 0.5 * k as f64 / t;
    }
    1.0 / (std::f64::consts::PI.sqrt() * t)
}

/// The first term of the image (reflection) series of the closed-closed
/// response: the exact inverse Laplace transform of
/// `4 q exp(a (1 - q)) / (1 + q)^2`, `q = sqrt(1 + 2 s / a)`:
/// ```text
/// E_0 = 2a exp(-a (1-theta)^2 / (2 theta)) [ (1 + 2 tau)/sqrt(pi tau) - (2 + a + 2 tau) erfcx(z) ]
/// tau = a theta / 2,   z = (a + 2 tau) / (2 sqrt(tau))
/// ```
fn e_image(theta: f64, a: f64) -> f64 {
    let tau = 0.5 * a * theta;
    let z = (a + 2.0 * tau) / (2.0 * tau.sqrt());
    let bracket = (1.0 + 2.0 * tau) / (std::f64::consts::PI * tau).sqrt() - (2.0 + a + 2.0 * tau) * erfcx_large(z);
    2.0 * a * (-a * (1.0 - theta).powi(2) / (2.0 * theta)).exp() * bracket
}

/// Exact dimensionless outlet response `E(theta)` of the closed-closed
/// (Danckwerts) axial dispersion model, `theta = t / t_m`, Peclet number `pe`.
///
/// Eigenfunction series (derived from `c_theta + c_x = c_xx / Pe` on
/// `[0, 1]`, `c - c_x/Pe = delta(theta)` at the inlet, `c_x = 0` at the outlet,
/// with `c = exp(Pe x/2 - Pe theta/4) v`):
/// ```text
/// E(theta) = exp(Pe/2) sum_n (-1)^(n+1) 8 mu_n^2 / (4 mu_n^2 + 4 Pe + Pe^2)
///            exp(-(Pe^2 + 4 mu_n^2) theta / (4 Pe)),
/// tan(mu_n) = Pe mu_n / (mu_n^2 - Pe^2/4),  mu_n in ((n-1) pi, n pi).
/// ```
/// In double precision the alternating series loses about
/// `Pe/2 (1 - theta/2) / ln 10` digits to cancellation (its terms carry
/// `exp(Pe/2 (1 - theta/2))`) and needs about `sqrt(Pe/theta)` terms. It is
/// therefore used only where the image series, whose reflections it would
/// neglect, is not accurate: for `theta >= 3` or
/// `a (3 - theta)^2 / (2 theta) <= 40` (`a = Pe/2`), where it loses at most
/// 6 digits (absolute error below about 1e-10). Elsewhere the first image
/// term (private `e_image`, exact transform of the direct path; the first
/// reflection is below `exp(-40)` times a modest factor) is used; it loses
/// about `log10(2 Pe)` digits near `theta = 1`. The two agree to 1e-9 where
/// both are valid (a test).
///
/// `theta <= 0` gives 0; `pe` must be positive (else NaN).
pub fn closed_vessel_e(theta: f64, pe: f64) -> f64 {
    if !(pe > 0.0 && pe.is_finite()) || theta.is_nan() {
        return f64::NAN;
    }
    if theta <= 0.0 {
        return 0.0;
    }
    let a = 0.5 * pe;
    if theta < 3.0 && a * (3.0 - theta).powi(2) / (2.0 * theta) > 40.0 {
        e_image(theta, a)
    } else {
        e_series(theta, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson weights times `h/3` for samples `f_0 .. f_{2m}`.
    fn simpson(f: &[f64], h: f64) -> f64 {
        let last = f.len() - 1;
        let s: f64 = f
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let w = if i == 0 || i == last {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * v
            })
            .sum();
        s * h / 3.0
    }

    fn closed_var(pe: f64) -> f64 {
        2.0 / pe - 2.0 / (pe * pe) * (1.0 - (-pe).exp())
    }

    #[test]
    fn eigenvalues_solve_the_characteristic_equation() {
        for a in [0.5, 2.5, 40.0] {
            for n in [1, 2, 3, 10, 100] {
                let mu: f64 = eigenvalue(a, n);
                let base = (n - 1) as f64 * std::f64::consts::PI;
                assert!(mu > base && mu < base + std::f64::consts::PI);
                // sin(mu)(mu^2 - a^2) - 2 a mu cos(mu) = 0, relative to the
                // size of its terms.
                let r = mu.sin() * (mu * mu - a * a) - 2.0 * a * mu * mu.cos();
                assert!(r.abs() < 1e-12 * (mu * mu + a * a), "a {a} n {n}: {r}");
            }
        }
    }

    #[test]
    fn erfcx_matches_reference_values() {
        // erfc(2) = 4.677734981047266e-3, erfc(3) = 2.209049699858544e-5
        // (tabulated to 16 digits). The continued fraction is converged and
        // exp(-z^2) adds a few ulps: 1e-14 relative.
        let e2 = erfcx_large(2.0) * (-4.0f64).exp();
        let e3 = erfcx_large(3.0) * (-9.0f64).exp();
        assert!((e2 / 4.677734981047266e-3 - 1.0).abs() < 1e-14, "{e2}");
        assert!((e3 / 2.209049699858544e-5 - 1.0).abs() < 1e-14, "{e3}");
        // Asymptotics: erfcx(z) ~ 1/(z sqrt(pi)) (1 - 1/(2 z^2) + 3/(4 z^4)
        // - 15/(8 z^6)); the next term 105/(16 z^8) is 1e-11 at z = 30.
        let z: f64 = 30.0;
        let asym = (1.0 - 0.5 / (z * z) + 0.75 / z.powi(4) - 1.875 / z.powi(6)) / (z * std::f64::consts::PI.sqrt());
        assert!((erfcx_large(z) / asym - 1.0).abs() < 1e-10);
    }

    #[test]
    fn series_and_image_forms_agree_where_both_hold() {
        // Pe = 40: the series loses 20 (1 - theta/2) / ln 10 digits (<= 6.5
        // at theta = 0.5: ~1e-10 absolute) and the reflection neglected by the
        // image term is below exp(-20 (3 - theta)^2 / (2 theta)) <= exp(-27)
        // for theta <= 1.2: agreement to 1e-8 absolute.
        let a = 20.0;
        for i in 0..=14 {
            let theta = 0.5 + 0.05 * i as f64;
            let (s, im) = (e_series(theta, a), e_image(theta, a));
            assert!((s - im).abs() < 1e-8, "theta {theta}: {s} vs {im}");
        }
        // Pe = 10 at small theta: both tiny and equal.
        let (s, im) = (e_series(0.05, 5.0), e_image(0.05, 5.0));
        assert!((s - im).abs() < 1e-12, "{s} vs {im}");
    }

    #[test]
    fn closed_vessel_e_is_normalised_with_mean_one_and_exact_variance() {
        // Simpson with h = 5e-4 on [0, 40]: the integrands are smooth (E is
        // flat at theta -> 0), so quadrature error is far below 1e-6; the
        // tail beyond theta = 40 decays faster than exp(-40 * 0.9). The
        // residuals observed are ~1e-13, so 1e-6 (the issue's tolerance)
        // also bounds the series' round-off with a wide margin.
        let h = 5e-4;
        let theta: Vec<f64> = (0..=80_000).map(|i| i as f64 * h).collect();
        for pe in [1.0, 5.0, 20.0, 80.0] {
            let e: Vec<f64> = theta.iter().map(|&t| closed_vessel_e(t, pe)).collect();
            let area = simpson(&e, h);
            let te: Vec<f64> = theta.iter().zip(&e).map(|(t, e)| t * e).collect();
            let mean = simpson(&te, h);
            let ve: Vec<f64> = theta.iter().zip(&e).map(|(t, e)| (t - 1.0).powi(2) * e).collect();
            let var = simpson(&ve, h);
            assert!((area - 1.0).abs() < 1e-6, "Pe {pe}: area {area}");
            assert!((mean - 1.0).abs() < 1e-6, "Pe {pe}: mean {mean}");
            assert!((var - closed_var(pe)).abs() < 1e-6, "Pe {pe}: var {var}");
        }
        assert_eq!(closed_vessel_e(0.0, 5.0), 0.0);
        assert!(closed_vessel_e(1.0, 0.0).is_nan());
    }

    #[test]
    fn pe_closed_inverts_the_variance() {
        for pe in [1e-3, 0.5, 1.0, 5.0, 20.0, 80.0, 1e4] {
            let got = pe_closed(closed_var_stable(pe)).unwrap();
            // Newton to round-off; the variance is well conditioned in Pe
            // (d ln g / d ln Pe between -1/3 Pe and -1), so 1e-10 relative.
            assert!((got / pe - 1.0).abs() < 1e-10, "{pe}: {got}");
        }
        assert!(pe_closed(1.0).is_none());
        assert!(pe_closed(0.0).is_none());
        assert!(pe_closed(f64::NAN).is_none());
    }

    fn closed_var_stable(pe: f64) -> f64 {
        closed_variance(pe).0
    }

    #[test]
    fn moments_by_hand() {
        // Triangle 0, 1, 0 at t = 0, 1, 2: area 1, mean 1, and the trapezoid
        // of (t-1)^2 c is 0.
        let m = moments(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        assert_eq!((m.area, m.t_m, m.sigma2), (1.0, 1.0, 0.0));
        // Non-uniform: c = 1 on t = 0, 1, 3: area 3, int t = 4.5, t_m = 1.5,
        // int (t-1.5)^2 = (2.25 + 0.25)/2 + (0.25 + 2.25)/2 * 2 = 3.75.
        let m = moments(&[0.0, 1.0, 3.0], &[1.0, 1.0, 1.0]).unwrap();
        assert_eq!((m.area, m.t_m), (3.0, 1.5));
        assert!((m.sigma2 - 1.25).abs() < 1e-15);
        assert!(moments(&[], &[]).is_none());
        assert!(moments(&[0.0, 1.0], &[0.0, 0.0]).is_none());
        assert!(moments(&[1.0, 0.0], &[1.0, 1.0]).is_none());
    }

    #[test]
    fn moments_pulse_removes_the_box_input() {
        // Exponential vessel (tau = 0.3 s, mean tau, variance tau^2) fed a box
        // of width 0.05 s: the outlet signal is known in closed form. dt = 1e-4
        // s: trapezoid error ~ (dt/tau)^2 ~ 1e-7; the kink at t = w costs
        // O(dt^2) too. 1e-5 relative is a safe band.
        let (tau, w) = (0.3, 0.05);
        let t: Vec<f64> = (0..=100_000).map(|i| i as f64 * 1e-4).collect();
        let c: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < w {
                    (1.0 - (-t / tau).exp()) / w
                } else {
                    ((-(t - w) / tau).exp() - (-t / tau).exp()) / w
                }
            })
            .collect();
        let raw = moments(&t, &c).unwrap();
        assert!((raw.t_m - (tau + w / 2.0)).abs() < 1e-5 * tau);
        let m = moments_pulse(&t, &c, w).unwrap();
        assert!((m.t_m / tau - 1.0).abs() < 1e-5, "{m:?}");
        assert!((m.sigma2 / (tau * tau) - 1.0).abs() < 1e-5, "{m:?}");
    }

    /// The issue's verification: the exact closed-vessel response for the
    /// reference riser (L = 1.57 m, U = 5.95 m/s, eps_bed = 0.98) with
    /// t_m = 0.5 s, sampled every 5e-4 s to 20 s, fed to `moments` and
    /// `d_ax_closed`, gives the D_ax of the chosen Pe within 1 % (the
    /// issue's criterion). E is flat to all orders at both ends of the
    /// window, so the trapezoid rule is far more accurate than its h^2
    /// bound (observed ~1e-13 relative); the t_m check at 1e-4 is the
    /// h^2 bound with margin.
    #[test]
    fn d_ax_closed_recovers_the_dispersion_of_an_exact_response() {
        let (l, u, eps, t_m) = (1.57, 5.95, 0.98, 0.5);
        let t: Vec<f64> = (0..=40_000).map(|i| i as f64 * 5e-4).collect();
        for pe in [5.0, 20.0, 80.0] {
            // Arbitrary signal scale: moments normalise.
            let c: Vec<f64> = t.iter().map(|&t| 3.0 * closed_vessel_e(t / t_m, pe) / t_m).collect();
            let m = moments(&t, &c).unwrap();
            let want = u / eps * l / pe;
            let got = d_ax_closed(u, l, &m, eps).unwrap();
            assert!((got / want - 1.0).abs() < 0.01, "Pe {pe}: {got} vs {want}");
            assert!((m.t_m / t_m - 1.0).abs() < 1e-4, "Pe {pe}: {m:?}");
        }
    }

    #[test]
    fn d_ax_small_is_the_large_pe_limit() {
        let (l, u, eps, t_m) = (1.57, 5.95, 0.98, 0.5);
        // With the exact variance, D_small / D = 1 - (1 - exp(-Pe))/Pe:
        // round-off only.
        for pe in [5.0, 80.0, 1e3] {
            let rtd = Rtd {
                area: 1.0,
                t_m,
                sigma2: closed_var_stable(pe) * t_m * t_m,
            };
            let want = u / eps * l / pe;
            let ratio = d_ax_small(u, l, &rtd, eps) / want;
            assert!((ratio - (1.0 - (1.0 - (-pe).exp()) / pe)).abs() < 1e-12);
        }
        // Sampled exact response at Pe = 400: within 1 % (ratio 0.9975).
        let pe = 400.0;
        let t: Vec<f64> = (0..=20_000).map(|i| i as f64 * 2.5e-4).collect();
        let c: Vec<f64> = t.iter().map(|&t| closed_vessel_e(t / t_m, pe)).collect();
        let m = moments(&t, &c).unwrap();
        let got = d_ax_small(u, l, &m, eps);
        let want = u / eps * l / pe;
        assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
    }
}
