//! Overall rate constant from the axial reactant profile (ANALYSES.md 2).
//!
//! Steady 1D plug flow `U dw/dz = -K_ov phi(z) w` integrates to
//! `ln w(z) = ln w(z_0) - (K_ov / U) Phi(z)`, `Phi(z) = int_{z_0}^{z} phi dz'`.
//! The inputs are per-row values at the row centres `z_k` (m, increasing): the
//! row-averaged solids fraction `phi_k` and reactant mass fraction `w_k`.
//!
//! Choices:
//! - `Phi` is the trapezoid rule over the row centres ([`cumulative_phi`]). It
//!   is exact for `phi` piecewise linear between row centres, and it is the
//!   discrete integral the fit regresses on, so a profile that obeys the
//!   discrete plug-flow law exactly gives `K_ov` exactly.
//! - The local form ([`local_k_ov`]) uses, between rows `k` and `k+1`, the mean
//!   `phi_s = (phi_k + phi_{k+1}) / 2` of the two rows: the same trapezoid
//!   slice of `Phi`, so integrating the local `K_ov` reproduces the fit on
//!   such a profile.
//! - Rows with `w <= 0` have no logarithm and are skipped by the fit; a local
//!   slice with `w <= 0` on either side or `phi_s <= 0` is NaN (kept, so the
//!   list stays aligned with the slices).

use serde::Serialize;

/// `Phi(z_k) = int_{z_0}^{z_k} phi dz` (m) by the trapezoid rule over the row
/// centres, `Phi(z_0) = 0`. Uses the actual spacing, so non-uniform `z` works.
/// Empty input gives an empty vector; `z` and `phi` are paired up to the
/// shorter length.
pub fn cumulative_phi(z: &[f64], phi: &[f64]) -> Vec<f64> {
    let n = z.len().min(phi.len());
    let mut out = Vec::with_capacity(n);
    let mut acc = 0.0;
    for k in 0..n {
        if k > 0 {
            acc += 0.5 * (phi[k] + phi[k - 1]) * (z[k] - z[k - 1]);
        }
        out.push(acc);
    }
    out
}

/// Result of the plug-flow fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlugFlowFit {
    /// Overall rate constant per particle volume, 1/s (minus the slope).
    pub k_ov: f64,
    /// Standard error of `k_ov` from the residuals (`n - 2` degrees of
    /// freedom), 1/s.
    pub se: f64,
    /// Coefficient of determination of `ln w` on `Phi / U` (NaN when `ln w` is
    /// constant over the window).
    pub r2: f64,
    /// Fitted `ln w` at `Phi = 0` (at the first row centre), dimensionless.
    pub intercept: f64,
    /// Rows in the fit.
    pub rows: usize,
}

/// Least-squares fit of `ln w_k` against `Phi(z_k) / U` (s) over the rows with
/// `z0 <= z_k <= z1` (m) and `w_k > 0`; `K_ov = -slope` (1/s). `u` is the
/// superficial gas velocity (m/s).
///
/// `None` with fewer than 3 rows in the window (no residual to estimate the
/// error from), with `u <= 0` or non-finite, or when `Phi` does not vary over
/// the window (no solids there: the slope is undefined).
pub fn fit_k_ov(z: &[f64], phi: &[f64], w: &[f64], u: f64, z0: f64, z1: f64) -> Option<PlugFlowFit> {
    if !(u.is_finite() && u > 0.0) {
        return None;
    }
    let cum = cumulative_phi(z, phi);
    let pts: Vec<(f64, f64)> = cum
        .iter()
        .zip(z)
        .zip(w)
        .filter(|((_, &zk), &wk)| zk >= z0 && zk <= z1 && wk > 0.0 && wk.is_finite())
        .map(|((&c, _), &wk)| (c / u, wk.ln()))
        .collect();
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ssr: f64 = pts.iter().map(|p| (p.1 - intercept - slope * p.0).powi(2)).sum();
    let se = (ssr / (nf - 2.0) / sxx).sqrt();
    let r2 = if syy > 0.0 { 1.0 - ssr / syy } else { f64::NAN };
    Some(PlugFlowFit {
        k_ov: -slope,
        se,
        r2,
        intercept,
        rows: n,
    })
}

/// Plug-flow contact efficiency `gamma_pf = K_ov / k_r` (dimensionless);
/// both in 1/s.
pub fn gamma_pf(k_ov: f64, k_r: f64) -> f64 {
    k_ov / k_r
}

/// Damköhler number `Da = k_r mean(phi) L / U` (dimensionless): `k_r` in 1/s,
/// `l` the riser height in m, `u` the superficial velocity in m/s.
pub fn damkohler(k_r: f64, mean_phi: f64, l: f64, u: f64) -> f64 {
    k_r * mean_phi * l / u
}

/// Apparent mass-transfer coefficients when all the extra resistance is put
/// at the particle surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Resistances {
    /// `k_mt a_v`, 1/s.
    pub k_mt_av: f64,
    /// `k_mt`, m/s.
    pub k_mt: f64,
}

/// Resistances in series `1/K_ov = 1/(k_mt a_v) + 1/k_r`, `a_v = 6 / d_p`
/// (1/m, `d_p` in m); `k_ov`, `k_r` in 1/s.
///
/// `None` unless `0 < K_ov < k_r` (and `d_p > 0`): with `K_ov >= k_r` the
/// measured rate is at or above the kinetic limit, so no finite mass-transfer
/// resistance is resolvable (the noise of `K_ov` dominates); with `K_ov <= 0`
/// no conversion was measured.
pub fn resistances(k_ov: f64, k_r: f64, d_p: f64) -> Option<Resistances> {
    if !(k_ov > 0.0 && k_ov < k_r && d_p > 0.0 && k_r.is_finite()) {
        return None;
    }
    let k_mt_av = k_ov * k_r / (k_r - k_ov);
    Some(Resistances {
        k_mt_av,
        k_mt: k_mt_av * d_p / 6.0,
    })
}

/// Local rate constant per slice between rows `k` and `k+1`:
/// `(z_mid, K_ov)` with `z_mid` in m and `K_ov` in 1/s,
/// `K_ov = -(U / (phi_s dz)) ln(w_{k+1}/w_k)`, `phi_s` the mean `phi` of the
/// two rows (module docs), `dz = z_{k+1} - z_k`.
pub fn local_k_ov(z: &[f64], phi: &[f64], w: &[f64], u: f64) -> Vec<(f64, f64)> {
    local_k_ov_dispersed(z, phi, w, u, 0.0)
}

/// Dispersion-corrected local rate constant (steady dispersed plug flow away
/// from the exit): `K_ov = -(1/(phi_s dz)) ln(r) [U - (D_ax/dz) ln(r)]`,
/// `r = w_{k+1}/w_k`, `d_ax` in m^2/s. `d_ax = 0` is [`local_k_ov`].
pub fn local_k_ov_dispersed(z: &[f64], phi: &[f64], w: &[f64], u: f64, d_ax: f64) -> Vec<(f64, f64)> {
    let n = z.len().min(phi.len()).min(w.len());
    (1..n)
        .map(|k| {
            let dz = z[k] - z[k - 1];
            let zm = 0.5 * (z[k] + z[k - 1]);
            let phi_s = 0.5 * (phi[k] + phi[k - 1]);
            if !(w[k] > 0.0 && w[k - 1] > 0.0 && phi_s > 0.0 && dz > 0.0) {
                return (zm, f64::NAN);
            }
            let lr = (w[k] / w[k - 1]).ln();
            (zm, -lr * (u - d_ax / dz * lr) / (phi_s * dz))
        })
        .collect()
}

/// The local rate constants as CSV, header `z_m,k_ov_1_s`.
pub fn local_k_ov_csv(points: &[(f64, f64)]) -> String {
    let mut s = String::from("z_m,k_ov_1_s\n");
    for (z, k) in points {
        s.push_str(&format!("{z:e},{k:e}\n"));
    }
    s
}

/// Relative effect of axial dispersion on `K_ov`: `D_ax phi K_ov / U^2`
/// (dimensionless; `d_ax` m^2/s, `k_ov` 1/s, `u` m/s).
pub fn dispersion_effect(d_ax: f64, mean_phi: f64, k_ov: f64, u: f64) -> f64 {
    d_ax * mean_phi * k_ov / (u * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A profile that obeys the discrete plug-flow law exactly:
    /// `ln w_k = ln w_0 - K Phi_k / U` with the trapezoid `Phi`.
    fn exact_profile(k: f64, u: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let dz = 0.02;
        let z: Vec<f64> = (0..60).map(|i| (i as f64 + 0.5) * dz).collect();
        let phi: Vec<f64> = z.iter().map(|z| 0.05 + 0.1 * (-3.0 * z).exp()).collect();
        let cum = cumulative_phi(&z, &phi);
        let w: Vec<f64> = cum.iter().map(|c| 0.8 * (-k * c / u).exp()).collect();
        (z, phi, w)
    }

    #[test]
    fn cumulative_phi_trapezoid_by_hand() {
        let c = cumulative_phi(&[0.0, 1.0, 3.0], &[1.0, 3.0, 1.0]);
        // (1+3)/2*1 = 2, then + (3+1)/2*2 = 4.
        assert_eq!(c, vec![0.0, 2.0, 6.0]);
        assert!(cumulative_phi(&[], &[]).is_empty());
    }

    #[test]
    fn fit_recovers_k_ov_of_an_exact_profile() {
        let (z, phi, w) = exact_profile(3.7, 5.95);
        let f = fit_k_ov(&z, &phi, &w, 5.95, 0.2, 1.0).unwrap();
        // Exact data: only round-off in ln and the sums (~1e-15 relative).
        assert!((f.k_ov - 3.7).abs() < 1e-10, "{f:?}");
        assert!(f.se < 1e-8);
        assert!((f.r2 - 1.0).abs() < 1e-12);
        assert!((f.intercept - 0.8f64.ln()).abs() < 1e-10);
        // Rows with centres in [0.2, 1.0]: 0.21 .. 0.99, i.e. 40 rows.
        assert_eq!(f.rows, 40);
    }

    #[test]
    fn fit_standard_error_by_hand() {
        // ln w = 0, -1.1, -1.9, -3.0 at Phi/U = 0, 1, 2, 3 (phi = 1, U = 1,
        // dz = 1, Phi = 0,1,2,3). Slope -0.98, intercept -0.03, residuals
        // 0.03, -0.09, 0.09, -0.03: SSR = 0.018, Sxx = 5, se = sqrt(0.018/2/5).
        let z = [0.0, 1.0, 2.0, 3.0];
        let phi = [1.0; 4];
        let w: Vec<f64> = [0.0f64, -1.1, -1.9, -3.0].iter().map(|v| v.exp()).collect();
        let f = fit_k_ov(&z, &phi, &w, 1.0, 0.0, 3.0).unwrap();
        assert!((f.k_ov - 0.98).abs() < 1e-12);
        assert!((f.intercept + 0.03).abs() < 1e-12);
        assert!((f.se - (0.018f64 / 10.0).sqrt()).abs() < 1e-12);
        // Syy = 4.82 for these ln w (mean -1.5).
        let syy = 1.5f64.powi(2) + 0.4f64.powi(2) + 0.4f64.powi(2) + 1.5f64.powi(2);
        assert!((f.r2 - (1.0 - 0.018 / syy)).abs() < 1e-12);
    }

    #[test]
    fn fit_rejects_short_or_degenerate_windows() {
        let (z, phi, w) = exact_profile(1.0, 1.0);
        assert!(fit_k_ov(&z, &phi, &w, 1.0, 0.0, 0.04).is_none()); // 2 rows
        assert!(fit_k_ov(&[], &[], &[], 1.0, 0.0, 1.0).is_none());
        assert!(fit_k_ov(&z, &phi, &w, 0.0, 0.0, 1.0).is_none());
        let zero = vec![0.0; z.len()];
        assert!(fit_k_ov(&z, &zero, &w, 1.0, 0.0, 1.0).is_none());
    }

    #[test]
    fn local_k_ov_is_constant_on_an_exact_profile() {
        let (z, phi, w) = exact_profile(2.5, 4.0);
        let loc = local_k_ov(&z, &phi, &w, 4.0);
        assert_eq!(loc.len(), z.len() - 1);
        // Each slice inverts its own trapezoid step: round-off only.
        for (zm, k) in &loc {
            assert!((k - 2.5).abs() < 1e-9, "z {zm}: {k}");
        }
        assert!((loc[0].0 - 0.02).abs() < 1e-15);
        let csv = local_k_ov_csv(&loc);
        assert!(csv.starts_with("z_m,k_ov_1_s\n"));
        assert_eq!(csv.lines().count(), loc.len() + 1);
    }

    #[test]
    fn dispersed_local_k_ov_inverts_the_dispersed_balance() {
        // For r = w_{k+1}/w_k constant (w = exp(-m z)), the discrete balance
        // with ln(r) = -m dz gives K phi = m U + D m^2 (the continuous
        // dispersed-plug-flow root), which the formula reproduces exactly.
        let (u, d, m, phi0) = (3.0, 0.05, 1.7, 0.1);
        let z: Vec<f64> = (0..10).map(|i| i as f64 * 0.05).collect();
        let w: Vec<f64> = z.iter().map(|z| (-m * z).exp()).collect();
        let phi = vec![phi0; z.len()];
        let expect = (m * u + d * m * m) / phi0;
        for (_, k) in local_k_ov_dispersed(&z, &phi, &w, u, d) {
            assert!((k - expect).abs() < 1e-12 * expect);
        }
        let plain = local_k_ov(&z, &phi, &w, u);
        assert!((plain[0].1 - m * u / phi0).abs() < 1e-12 * expect);
        // Relative effect of dispersion D phi K / U^2 with K = m U / phi.
        let eff = dispersion_effect(d, phi0, m * u / phi0, u);
        assert!((eff - d * m / u).abs() < 1e-15);
    }

    #[test]
    fn local_k_ov_marks_unusable_slices_nan() {
        let loc = local_k_ov(&[0.0, 1.0, 2.0], &[0.1, 0.1, 0.0], &[1.0, 0.0, 0.5], 1.0);
        assert!(loc[0].1.is_nan() && loc[1].1.is_nan());
        assert!(local_k_ov(&[], &[], &[], 1.0).is_empty());
    }

    #[test]
    fn resistances_in_series() {
        // K_ov = 2, k_r = 6: 1/(k_mt a_v) = 1/2 - 1/6 = 1/3, k_mt a_v = 3;
        // d_p = 1.2e-4: a_v = 5e4, k_mt = 6e-5.
        let r = resistances(2.0, 6.0, 1.2e-4).unwrap();
        assert!((r.k_mt_av - 3.0).abs() < 1e-14);
        assert!((r.k_mt - 6e-5).abs() < 1e-19);
        assert!(resistances(6.0, 6.0, 1e-4).is_none());
        assert!(resistances(7.0, 6.0, 1e-4).is_none());
        assert!(resistances(0.0, 6.0, 1e-4).is_none());
        assert_eq!(gamma_pf(2.0, 8.0), 0.25);
        // Da = 10 * 0.05 * 2 / 4 = 0.25.
        assert!((damkohler(10.0, 0.05, 2.0, 4.0) - 0.25).abs() < 1e-15);
    }
}
