//! The riser report: what a run's [`Sampler`] holds, put through the pure
//! analyses of [`crate::analysis`], written as JSON, CSV and SVG charts in
//! `OUT/riser/` (ANALYSES.md sections 1–6).
//!
//! Files: `analysis.json` (every headline number with its uncertainty, the
//! steadiness verdicts and the warnings), `series.csv` (every gas step),
//! `profiles.csv` (axial profiles of the time averages), `local_k_ov.csv`,
//! `clusters.csv` (one row per cluster and snapshot), `cluster_nearness.csv`
//! (per snapshot: the largest projected `phi`, the largest region above the
//! edge threshold, the cells above each threshold), `gamma_pdf.csv`,
//! `gamma_vs_deq.csv`, `re_pdf.csv`, `kmt_pdf.csv`, `kmt_map.csv`,
//! `tracer.csv`, a chart `*.svg` beside each, and for ParaView
//! `averages.vti` (time-averaged phi, w, gas and solids velocity per cell)
//! and `kmt_map.vti` (the particle-averaged k_mt over x–z).
//!
//! Choices:
//! - uncertainties of time series (holdup, pressure drop, outlet flux,
//!   outlet composition) are batch means over [`BATCHES`] equal batches of
//!   the averaging window; of per-snapshot statistics, the standard error
//!   over snapshots; of the cluster-averaged `gamma_cl`, the standard error
//!   over clusters;
//! - the mean solids fraction of `Da` and of the dispersion estimate, and the
//!   bed voidage of `D_ax`, are over the rows below the outlet (the bend is
//!   not part of the riser's bed);
//! - `L` in `Da` and `D_ax` is the height of the domain;
//! - the dispersion-corrected `K_ov` is the solids-weighted mean of the
//!   local dispersed-plug-flow `K_ov(z)` over the fit window, reported with
//!   the same mean of the undispersed local values, so the ratio isolates the
//!   correction from the difference between local and fitted values.

use crate::analysis::clusters::{self, Cluster, Nearness};
use crate::analysis::plugflow::{self, PlugFlowFit, Resistances};
use crate::analysis::rtd::{self, Rtd};
use crate::analysis::stats::{self, Histogram, MeanSe, Steadiness};
use crate::dem::insertion::SolidsBudget;
use crate::output::plot::{Plot, Series, Style};
use crate::sampling::Sampler;
use serde::Serialize;
use std::path::Path;

/// Batches of the batch-means standard errors.
pub const BATCHES: usize = 10;

/// One row of the axial profiles.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ProfileRow {
    /// Row-centre height, m.
    pub z: f64,
    pub phi: f64,
    /// Area mean of the time-averaged reactant mass fraction.
    pub w: f64,
    /// Flux-weighted ("cup") mean, `sum eps u_z w / sum eps u_z`.
    pub w_cup: f64,
    /// Mean gas velocity (interstitial, cell-centred), m/s.
    pub u_gas: f64,
    /// Solids-volume-weighted mean particle velocity, m/s (NaN: no particles).
    pub v_solids: f64,
    /// `int phi dz` from the first row, m.
    pub cum_phi: f64,
}

/// The tracer-pulse analysis.
#[derive(Debug, Clone, Serialize)]
pub struct RtdReport {
    pub pulse_start: f64,
    pub pulse_width: f64,
    pub moments: Rtd,
    /// m^2/s
    pub d_ax_small: f64,
    /// m^2/s (closed vessel; None when the variance has no closed-vessel Peclet number)
    pub d_ax_closed: Option<f64>,
    /// `D_ax phi K_ov / U^2` with the closed-vessel (else small-dispersion) D_ax.
    pub dispersion_effect: f64,
    /// Solids-weighted mean of the local dispersed K_ov over the fit window, 1/s.
    pub k_ov_dispersed: f64,
    /// The same mean of the undispersed local K_ov, 1/s.
    pub k_ov_local: f64,
    /// `k_ov_dispersed / k_ov_local - 1`.
    pub correction: f64,
    /// Whether the outlet signal had returned below 1 % of its peak by the end.
    pub complete: bool,
}

/// Cluster statistics.
#[derive(Debug, Clone, Serialize)]
pub struct ClusterReport {
    pub snapshots: u64,
    pub clusters: usize,
    /// Mean clusters per snapshot.
    pub per_snapshot: f64,
    /// Cluster-averaged `gamma_cl`.
    pub gamma: MeanSe,
    /// Mean `gamma_cl` per equivalent-diameter bin (bin centre, m).
    pub gamma_vs_deq: Vec<(f64, MeanSe)>,
    /// Mean projected area, m^2.
    pub mean_area: f64,
    /// How near the snapshots came to the thresholds (what a run with no
    /// clusters has to show): see [`Nearness`].
    pub nearness: NearnessReport,
}

/// How near the snapshots came to holding clusters, over all of them.
#[derive(Debug, Clone, Serialize)]
pub struct NearnessReport {
    /// The largest projected `phi` of any snapshot.
    pub max_phi: f64,
    /// The per-snapshot largest projected `phi`: mean and standard error
    /// (batch means over [`BATCHES`]).
    pub snapshot_max_phi: MeanSe,
    /// The largest area (m^2) of a region above `phi_edge` in any snapshot.
    pub largest_edge_area: f64,
    /// The fraction of projected cells (all snapshots) above `phi_edge` and
    /// above `phi_core`.
    pub frac_above_edge: f64,
    pub frac_above_core: f64,
}

fn nearness_report(rows: &[Nearness]) -> NearnessReport {
    let maxes: Vec<f64> = rows.iter().map(|r| r.max_phi).collect();
    let (edge, core, cells) = rows.iter().fold((0u64, 0u64, 0u64), |(e, c, n), r| {
        (e + r.cells_above_edge, c + r.cells_above_core, n + r.cells)
    });
    let frac = |x: u64| if cells > 0 { x as f64 / cells as f64 } else { f64::NAN };
    NearnessReport {
        max_phi: maxes.iter().copied().fold(f64::NAN, f64::max),
        snapshot_max_phi: stats::batch_means(&maxes, BATCHES),
        largest_edge_area: rows.iter().map(|r| r.largest_edge_area).fold(f64::NAN, f64::max),
        frac_above_edge: frac(edge),
        frac_above_core: frac(core),
    }
}

/// Particle-level statistics.
#[derive(Debug, Clone, Serialize)]
pub struct ParticleReport {
    /// Mean `k_mt`, m/s, over snapshots: all, dense, dilute.
    pub k_mt: [MeanSe; 3],
    /// Mean `Re_p` over snapshots: all, dense, dilute.
    pub re: [MeanSe; 3],
}

/// Everything the riser analyses report.
#[derive(Debug, Clone, Serialize)]
pub struct RiserReport {
    /// Averaging window, s.
    pub start: f64,
    pub end: f64,
    pub samples: u64,
    /// Superficial gas velocity, m/s.
    pub u: f64,
    /// 1/s
    pub k_r: f64,
    /// m
    pub d_p: f64,
    /// Mobile solids volume fraction of the domain.
    pub holdup: MeanSe,
    pub holdup_steadiness: Option<Steadiness>,
    /// Outlet solids flux over the cross-section, kg/(m^2 s).
    pub outlet_flux: MeanSe,
    pub outlet_flux_steadiness: Option<Steadiness>,
    /// The feed's flux over the cross-section, kg/(m^2 s).
    pub inlet_flux: f64,
    /// Pressure drop bottom row to top fit row, Pa.
    pub dp: MeanSe,
    /// `1 - w_out` (flux-weighted outlet mass fraction of the reactant).
    pub conversion: MeanSe,
    /// Mean solids fraction below the outlet.
    pub mean_phi: f64,
    /// Fit window, m.
    pub fit_window: [f64; 2],
    pub fit: Option<PlugFlowFit>,
    pub gamma_pf: Option<f64>,
    pub damkohler: f64,
    pub resistances: Option<Resistances>,
    pub rtd: Option<RtdReport>,
    pub clusters: ClusterReport,
    pub particles: ParticleReport,
    pub solids: Option<SolidsBudget>,
    /// Wall time per simulated second, s (filled by the caller).
    pub wall_per_simulated_second: f64,
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub profiles: Vec<ProfileRow>,
    #[serde(skip)]
    pub local_k_ov: Vec<(f64, f64)>,
    #[serde(skip)]
    pub tracer: Vec<(f64, f64)>,
}

fn batches(x: &[f64]) -> MeanSe {
    if x.len() < BATCHES {
        return stats::mean_se(x);
    }
    stats::batch_means(x, BATCHES)
}

/// Analyse what the sampler holds.
pub fn analyse(s: &Sampler, solids: Option<SolidsBudget>) -> RiserReport {
    let mut warnings = Vec::new();
    let start = s.spec.start;
    let rows: Vec<_> = s.series.iter().filter(|r| r.time >= start * (1.0 - 1e-12)).copied().collect();
    let end = s.series.last().map(|r| r.time).unwrap_or(0.0);
    if rows.is_empty() {
        warnings.push(format!(
            "the run ended at t = {end:.4} s, before the averaging start analysis.start = {start} s: no averages"
        ));
    }
    let area = s.cross_section();
    let holdups: Vec<f64> = rows.iter().map(|r| r.holdup).collect();
    let holdup = batches(&holdups);
    let holdup_steadiness = (holdups.len() >= 4 * BATCHES).then(|| stats::is_steady(&holdups, BATCHES / 2));
    // Outlet flux per window of the averaging period.
    let nw = 2 * BATCHES;
    let fluxes: Vec<f64> = if rows.len() > nw {
        let m = rows.len() / nw;
        (0..nw)
            .map(|b| {
                let (a, z) = (&rows[b * m], &rows[(b + 1) * m - 1]);
                let dt = z.time - a.time;
                if dt > 0.0 {
                    (z.solids_out - a.solids_out) / (dt * area)
                } else {
                    f64::NAN
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let outlet_flux = if let (Some(a), Some(z)) = (rows.first(), rows.last()) {
        let mut m = stats::mean_se(&fluxes);
        if z.time > a.time {
            m.mean = (z.solids_out - a.solids_out) / ((z.time - a.time) * area);
        }
        m
    } else {
        MeanSe::EMPTY
    };
    let outlet_flux_steadiness = (fluxes.len() >= 2 * BATCHES).then(|| stats::is_steady(&fluxes, BATCHES / 2));
    // What a series that is zero throughout means (its standard errors are
    // zero too, so "not steady" would say less than this).
    for (name, st, when_zero) in [
        ("solids holdup", &holdup_steadiness, "no solids in the riser"),
        (
            "outlet solids flux",
            &outlet_flux_steadiness,
            "no solids have left through the outlet yet, so the outlet flux and the solids balance say nothing",
        ),
    ] {
        match st {
            Some(v) if !v.steady && v.first.mean == 0.0 && v.second.mean == 0.0 && v.combined_se == 0.0 => warnings.push(format!(
                "warning: the {name} is zero over the whole averaging window: {when_zero}; run longer"
            )),
            Some(v) if !v.steady => warnings.push(format!(
                "warning: the {name} is not statistically steady over the averaging window (halves {:.4e} and {:.4e}, difference above 3 combined standard errors {:.2e}); start the averages later or run longer",
                v.first.mean, v.second.mean, v.combined_se
            )),
            None => warnings.push(format!(
                "warning: too few samples to judge whether the {name} is steady"
            )),
            _ => {}
        }
    }
    let inlet_flux = match (s.series.first(), s.series.last()) {
        (Some(a), Some(z)) if z.time > a.time => (z.solids_in - a.solids_in) / ((z.time - a.time) * area),
        _ => f64::NAN,
    };
    let dp = batches(&rows.iter().map(|r| r.dp).collect::<Vec<_>>());
    let conversion = {
        let c: Vec<f64> = rows.iter().map(|r| 1.0 - r.w_out).filter(|v| v.is_finite()).collect();
        batches(&c)
    };
    // Profiles.
    let [nx, ny, nz] = s.n;
    let a = &s.avg;
    let ns = a.samples.max(1) as f64;
    let mut profiles = Vec::with_capacity(nz);
    for k in 0..nz {
        let (mut phi, mut w, mut num, mut den, mut ug, mut vs, mut vol) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for j in 0..ny {
            for i in 0..nx {
                let c = i + nx * (j + ny * k);
                phi += a.phi[c];
                w += a.w[c];
                num += a.cup_num[c];
                den += a.cup_den[c];
                ug += a.ug[2][c];
                vs += a.vs[2][c];
                vol += a.vol_s[c];
            }
        }
        let m = (nx * ny) as f64 * ns;
        profiles.push(ProfileRow {
            z: s.origin[2] + (k as f64 + 0.5) * s.h[2],
            phi: phi / m,
            w: w / m,
            w_cup: if den != 0.0 { num / den } else { f64::NAN },
            u_gas: ug / m,
            v_solids: if vol > 0.0 { vs / vol } else { f64::NAN },
            cum_phi: 0.0,
        });
    }
    let z: Vec<f64> = profiles.iter().map(|p| p.z).collect();
    let phi: Vec<f64> = profiles.iter().map(|p| p.phi).collect();
    let w: Vec<f64> = profiles.iter().map(|p| p.w).collect();
    for (p, c) in profiles.iter_mut().zip(plugflow::cumulative_phi(&z, &phi)) {
        p.cum_phi = c;
    }
    let below: Vec<f64> = profiles.iter().filter(|p| p.z < s.z_outlet).map(|p| p.phi).collect();
    let mean_phi = if below.is_empty() {
        f64::NAN
    } else {
        below.iter().sum::<f64>() / below.len() as f64
    };
    let fit_window = [s.spec.fit_start, s.fit_end];
    let fit = if s.reactant.is_some() && a.samples > 0 {
        plugflow::fit_k_ov(&z, &phi, &w, s.u, fit_window[0], fit_window[1])
    } else {
        None
    };
    if s.reactant.is_some() && a.samples > 0 && fit.is_none() {
        warnings.push("warning: no K_ov fit (fewer than 3 rows in the fit window, or no solids there)".into());
    }
    if let Some(f) = &fit {
        if f.r2.is_nan() || f.r2 < 0.9 {
            warnings.push(format!(
                "warning: the K_ov fit is poor (R2 = {:.3}): ln w is not linear in Phi/U over the fit window; the reactant profile may not be developed yet (start the averages later) or the window may include the entry or exit regions",
                f.r2
            ));
        }
    }
    let height = s.h[2] * nz as f64;
    let gamma_pf = fit.map(|f| plugflow::gamma_pf(f.k_ov, s.k_r));
    let damkohler = plugflow::damkohler(s.k_r, mean_phi, height, s.u);
    let resistances = fit.and_then(|f| plugflow::resistances(f.k_ov, s.k_r, s.d_p));
    let local_k_ov = plugflow::local_k_ov(&z, &phi, &w, s.u);
    // Tracer pulse.
    let mut tracer = Vec::new();
    let rtd = match s.pulse {
        Some((t0, width)) if s.tracer.is_some() => {
            let pts: Vec<(f64, f64)> = s
                .series
                .iter()
                .filter(|r| r.time >= t0 && r.tracer_out.is_finite())
                .map(|r| (r.time - t0, r.tracer_out))
                .collect();
            tracer = pts.clone();
            let (t, c): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
            let peak = c.iter().cloned().fold(0.0, f64::max);
            let complete = c.last().is_some_and(|&l| l < 0.01 * peak);
            if !complete {
                warnings.push(
                    "warning: the tracer signal at the outlet had not decayed below 1 % of its peak by the end: the RTD moments are truncated".into(),
                );
            }
            rtd::moments_pulse(&t, &c, width).map(|m| {
                let eps_bed = 1.0 - mean_phi;
                let d_small = rtd::d_ax_small(s.u, height, &m, eps_bed);
                let d_closed = rtd::d_ax_closed(s.u, height, &m, eps_bed);
                let d = d_closed.unwrap_or(d_small);
                let k_ov = fit.map(|f| f.k_ov).unwrap_or(f64::NAN);
                let disp = plugflow::local_k_ov_dispersed(&z, &phi, &w, s.u, d);
                let wmean = |pts: &[(f64, f64)]| -> f64 {
                    let (mut num, mut den) = (0.0, 0.0);
                    for (k, (zk, kv)) in pts.iter().enumerate() {
                        if *zk >= fit_window[0] && *zk <= fit_window[1] && kv.is_finite() {
                            let ph = 0.5 * (phi[k] + phi[k + 1]);
                            num += ph * kv;
                            den += ph;
                        }
                    }
                    if den > 0.0 {
                        num / den
                    } else {
                        f64::NAN
                    }
                };
                let (kd, kl) = (wmean(&disp), wmean(&local_k_ov));
                RtdReport {
                    pulse_start: t0,
                    pulse_width: width,
                    moments: m,
                    d_ax_small: d_small,
                    d_ax_closed: d_closed,
                    dispersion_effect: plugflow::dispersion_effect(d, mean_phi, k_ov, s.u),
                    k_ov_dispersed: kd,
                    k_ov_local: kl,
                    correction: kd / kl - 1.0,
                    complete,
                }
            })
        }
        _ => None,
    };
    // Clusters.
    let cl: &[Cluster] = &s.clusters;
    let max_deq = cl.iter().map(|c| c.d_eq).fold(0.0, f64::max);
    let edges: Vec<f64> = (0..=8).map(|i| max_deq * i as f64 / 8.0).collect();
    let clusters_report = ClusterReport {
        snapshots: s.snapshots,
        clusters: cl.len(),
        per_snapshot: if s.snapshots > 0 {
            cl.len() as f64 / s.snapshots as f64
        } else {
            f64::NAN
        },
        gamma: clusters::gamma_summary(cl),
        gamma_vs_deq: if max_deq > 0.0 {
            clusters::gamma_vs_deq(cl, &edges)
        } else {
            Vec::new()
        },
        mean_area: if cl.is_empty() {
            f64::NAN
        } else {
            cl.iter().map(|c| c.area).sum::<f64>() / cl.len() as f64
        },
        nearness: nearness_report(&s.nearness),
    };
    let ps = &s.particles;
    let col = |v: &[[f64; 3]], q: usize| -> MeanSe {
        let x: Vec<f64> = v.iter().map(|r| r[q]).filter(|x| x.is_finite()).collect();
        stats::mean_se(&x)
    };
    let particles = ParticleReport {
        k_mt: std::array::from_fn(|q| col(&ps.kmt_means, q)),
        re: std::array::from_fn(|q| col(&ps.re_means, q)),
    };
    if let Some(b) = &solids {
        if b.imbalance != 0 {
            warnings.push(format!(
                "error: the solids count does not close: imbalance {} particles",
                b.imbalance
            ));
        }
    }
    RiserReport {
        start,
        end,
        samples: a.samples,
        u: s.u,
        k_r: s.k_r,
        d_p: s.d_p,
        holdup,
        holdup_steadiness,
        outlet_flux,
        outlet_flux_steadiness,
        inlet_flux,
        dp,
        conversion,
        mean_phi,
        fit_window,
        fit,
        gamma_pf,
        damkohler,
        resistances,
        rtd,
        clusters: clusters_report,
        particles,
        solids,
        wall_per_simulated_second: f64::NAN,
        warnings,
        profiles,
        local_k_ov,
        tracer,
    }
}

fn hist_csv(h: &[(&str, &Histogram)]) -> String {
    let mut s = String::from("centre");
    for (n, _) in h {
        s.push_str(&format!(",pdf_{n}"));
    }
    s.push('\n');
    let d: Vec<Vec<(f64, f64)>> = h.iter().map(|(_, h)| h.density()).collect();
    for r in 0..d[0].len() {
        s.push_str(&format!("{:e}", d[0][r].0));
        for col in &d {
            s.push_str(&format!(",{:e}", col[r].1));
        }
        s.push('\n');
    }
    s
}

/// Write the report and its tables and charts into `dir`.
pub fn write(dir: &Path, s: &Sampler, r: &RiserReport) -> std::io::Result<()> {
    use crate::output::{write_atomic, write_csv, write_json};
    std::fs::create_dir_all(dir)?;
    write_json(&dir.join("analysis.json"), r)?;
    write_csv(&dir.join("series.csv"), &s.series)?;
    write_csv(&dir.join("profiles.csv"), &r.profiles)?;
    write_atomic(&dir.join("local_k_ov.csv"), plugflow::local_k_ov_csv(&r.local_k_ov).as_bytes())?;
    write_atomic(&dir.join("clusters.csv"), clusters::clusters_csv(&s.clusters).as_bytes())?;
    write_atomic(&dir.join("cluster_nearness.csv"), clusters::nearness_csv(&s.nearness).as_bytes())?;
    let mut tr = String::from("t_from_pulse_s,tracer_out\n");
    for (t, c) in &r.tracer {
        tr.push_str(&format!("{t:e},{c:e}\n"));
    }
    write_atomic(&dir.join("tracer.csv"), tr.as_bytes())?;
    let ps = &s.particles;
    write_atomic(
        &dir.join("re_pdf.csv"),
        hist_csv(&[("all", &ps.re_all), ("dense", &ps.re_dense), ("dilute", &ps.re_dilute)]).as_bytes(),
    )?;
    write_atomic(
        &dir.join("kmt_pdf.csv"),
        hist_csv(&[("all", &ps.kmt_all), ("dense", &ps.kmt_dense), ("dilute", &ps.kmt_dilute)]).as_bytes(),
    )?;
    let gh = gamma_histogram(&s.clusters);
    write_atomic(&dir.join("gamma_pdf.csv"), gh.to_csv().as_bytes())?;
    let mut gd = String::from("d_eq_m,gamma_mean,gamma_se,n\n");
    for (d, m) in &r.clusters.gamma_vs_deq {
        gd.push_str(&format!("{d:e},{:e},{:e},{}\n", m.mean, m.se, m.n));
    }
    write_atomic(&dir.join("gamma_vs_deq.csv"), gd.as_bytes())?;
    let map = ps.kmt_map.mean();
    let mut km = String::from("x_m,z_m,k_mt_m_s\n");
    for k in 0..s.n[2] {
        for i in 0..s.n[0] {
            let (x, z) = (s.origin[0] + (i as f64 + 0.5) * s.h[0], s.origin[2] + (k as f64 + 0.5) * s.h[2]);
            km.push_str(&format!("{x:e},{z:e},{:e}\n", map[i + s.n[0] * k]));
        }
    }
    write_atomic(&dir.join("kmt_map.csv"), km.as_bytes())?;
    // For ParaView: the time-averaged cell fields and the k_mt map.
    let a = &s.avg;
    let m = 1.0 / a.samples.max(1) as f64;
    let nc = a.phi.len();
    let mean = |v: &[f64]| v.iter().map(|x| x * m).collect::<Vec<f64>>();
    let vec3 = |f: &dyn Fn(usize, usize) -> f64| {
        (0..nc)
            .flat_map(|c| (0..3).map(move |d| (c, d)))
            .map(|(c, d)| f(c, d))
            .collect::<Vec<f64>>()
    };
    let ug = vec3(&|c, d| a.ug[d][c] * m);
    let vs = vec3(&|c, d| if a.vol_s[c] > 0.0 { a.vs[d][c] / a.vol_s[c] } else { f64::NAN });
    crate::output::vtk::write_cell_image(
        &dir.join("averages.vti"),
        s.n,
        s.h,
        s.origin,
        &[
            ("phi", 1, &mean(&a.phi)),
            ("w", 1, &mean(&a.w)),
            ("gas_velocity", 3, &ug),
            ("solids_velocity", 3, &vs),
        ],
    )?;
    crate::output::vtk::write_cell_image(
        &dir.join("kmt_map.vti"),
        [s.n[0], 1, s.n[2]],
        [s.h[0], s.h[1] * s.n[1] as f64, s.h[2]],
        s.origin,
        &[("k_mt", 1, &map)],
    )?;
    charts(dir, s, r, &gh)
}

/// The pdf of the cluster contact efficiency, 0 to 1.5 in 30 bins.
fn gamma_histogram(clusters: &[Cluster]) -> Histogram {
    let mut h = Histogram::new(0.0, 1.5, 30);
    for c in clusters {
        h.add(c.gamma_cl);
    }
    h
}

fn finite(pts: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    pts.into_iter().filter(|(a, b)| a.is_finite() && b.is_finite()).collect()
}

fn charts(dir: &Path, s: &Sampler, r: &RiserReport, gh: &Histogram) -> std::io::Result<()> {
    let area = s.cross_section();
    Plot::new("Solids holdup", "t [s]", "mobile solids volume fraction [-]")
        .with(Series::new(
            "holdup",
            finite(s.series.iter().map(|q| (q.time, q.holdup))),
            Style::Line,
        ))
        .write(&dir.join("holdup.svg"))?;
    Plot::new(
        "Solids fed and removed per cross-section",
        "t [s]",
        "cumulative mass / area [kg/m2]",
    )
    .with(Series::new(
        "fed",
        finite(s.series.iter().map(|q| (q.time, q.solids_in / area))),
        Style::Line,
    ))
    .with(Series::new(
        "removed",
        finite(s.series.iter().map(|q| (q.time, q.solids_out / area))),
        Style::Line,
    ))
    .write(&dir.join("solids.svg"))?;
    Plot::new("Axial solids profile (time average)", "z [m]", "phi [-]")
        .with(Series::new("phi", finite(r.profiles.iter().map(|p| (p.z, p.phi))), Style::Line))
        .write(&dir.join("phi_profile.svg"))?;
    Plot::new("Axial reactant profile (time average)", "z [m]", "w [-]")
        .with(Series::new("area mean", finite(r.profiles.iter().map(|p| (p.z, p.w))), Style::Line))
        .with(Series::new(
            "cup mean",
            finite(r.profiles.iter().map(|p| (p.z, p.w_cup))),
            Style::Dashed,
        ))
        .write(&dir.join("w_profile.svg"))?;
    let mut fitp = Plot::new("Plug-flow fit", "Phi / U [s]", "ln w [-]").with(Series::new(
        "ln w",
        finite(r.profiles.iter().map(|p| (p.cum_phi / s.u, p.w.ln()))),
        Style::Markers,
    ));
    if let Some(f) = r.fit {
        let line: Vec<(f64, f64)> = r
            .profiles
            .iter()
            .filter(|p| p.z >= r.fit_window[0] && p.z <= r.fit_window[1])
            .map(|p| (p.cum_phi / s.u, f.intercept - f.k_ov * p.cum_phi / s.u))
            .collect();
        fitp = fitp.with(Series::new(format!("fit K_ov = {:.3} 1/s", f.k_ov), line, Style::Dashed));
    }
    fitp.write(&dir.join("k_ov_fit.svg"))?;
    Plot::new("Local overall rate constant", "z [m]", "K_ov(z) [1/s]")
        .with(Series::new("local", finite(r.local_k_ov.iter().copied()), Style::Line))
        .write(&dir.join("local_k_ov.svg"))?;
    Plot::new("Outlet tracer after the pulse", "t - t_pulse [s]", "w_tracer [-]")
        .with(Series::new("outlet", finite(r.tracer.iter().copied()), Style::Line))
        .write(&dir.join("tracer.svg"))?;
    let ps = &s.particles;
    let pdf = |h: &Histogram| finite(h.density().into_iter().filter(|p| p.1 > 0.0));
    let mut re = Plot::new("Particle Reynolds number", "Re_p [-]", "pdf")
        .with(Series::new("all", pdf(&ps.re_all), Style::Line))
        .with(Series::new("dense", pdf(&ps.re_dense), Style::Line))
        .with(Series::new("dilute", pdf(&ps.re_dilute), Style::Line));
    re.x_log = true;
    re.write(&dir.join("re_pdf.svg"))?;
    Plot::new("Mass-transfer coefficient", "k_mt [m/s]", "pdf [s/m]")
        .with(Series::new("all", pdf(&ps.kmt_all), Style::Line))
        .with(Series::new("dense", pdf(&ps.kmt_dense), Style::Line))
        .with(Series::new("dilute", pdf(&ps.kmt_dilute), Style::Line))
        .write(&dir.join("kmt_pdf.svg"))?;
    Plot::new("Cluster contact efficiency", "gamma_cl [-]", "pdf")
        .with(Series::new("clusters", finite(gh.density()), Style::LineMarkers))
        .write(&dir.join("gamma_pdf.svg"))?;
    Plot::new("Cluster contact efficiency against size", "d_eq [m]", "mean gamma_cl [-]")
        .with(Series::new(
            "bins",
            finite(r.clusters.gamma_vs_deq.iter().map(|(d, m)| (*d, m.mean))),
            Style::LineMarkers,
        ))
        .write(&dir.join("gamma_vs_deq.svg"))?;
    Ok(())
}

/// A few lines for the terminal: the headline numbers with uncertainties.
pub fn headline(r: &RiserReport) -> String {
    let ms = |m: &MeanSe, unit: &str| format!("{:.4e} ± {:.1e} {unit}", m.mean, m.se);
    let mut s = format!(
        "riser analyses over t = {:.3} .. {:.3} s ({} samples, {} snapshots)\n",
        r.start, r.end, r.samples, r.clusters.snapshots
    );
    s += &format!("  solids holdup        {}\n", ms(&r.holdup, ""));
    s += &format!(
        "  outlet solids flux   {}   (fed {:.3} kg/(m2 s))\n",
        ms(&r.outlet_flux, "kg/(m2 s)"),
        r.inlet_flux
    );
    s += &format!("  pressure drop        {}\n", ms(&r.dp, "Pa"));
    s += &format!("  conversion           {}\n", ms(&r.conversion, ""));
    if let Some(f) = &r.fit {
        s += &format!(
            "  K_ov                 {:.4} ± {:.2e} 1/s (R2 {:.4}, {} rows); gamma_pf {:.4}; Da {:.4}\n",
            f.k_ov,
            f.se,
            f.r2,
            f.rows,
            r.gamma_pf.unwrap_or(f64::NAN),
            r.damkohler
        );
    }
    if let Some(t) = &r.rtd {
        s += &format!(
            "  RTD                  t_m {:.4} s, D_ax {:.3e} m2/s (closed) / {:.3e} (small), K_ov correction {:+.2} %\n",
            t.moments.t_m,
            t.d_ax_closed.unwrap_or(f64::NAN),
            t.d_ax_small,
            100.0 * t.correction
        );
    }
    s += &format!(
        "  clusters             {} ({:.2} per snapshot), mean gamma_cl {}\n",
        r.clusters.clusters,
        r.clusters.per_snapshot,
        ms(&r.clusters.gamma, "")
    );
    let n = &r.clusters.nearness;
    s += &format!(
        "  projected phi        max {:.3} (per snapshot {:.3} ± {:.1e}); largest region above the edge {:.1} mm2; cells above edge / core {:.2e} / {:.2e}\n",
        n.max_phi,
        n.snapshot_max_phi.mean,
        n.snapshot_max_phi.se,
        1e6 * n.largest_edge_area,
        n.frac_above_edge,
        n.frac_above_core
    );
    s += &format!(
        "  k_mt dense / dilute  {} / {}\n",
        ms(&r.particles.k_mt[1], "m/s"),
        ms(&r.particles.k_mt[2], "m/s")
    );
    s
}
