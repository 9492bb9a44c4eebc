//! Checks of the riser area: the analyses on synthetic input with known
//! answers, the short reduced riser's exact budgets, and the trends of
//! ANALYSES.md section 7 on the reduced-riser scans (full tier, hours).

use super::registry::CheckFn;
use super::{e2s, CheckContext, CheckOutput, Measured};
use crate::analysis::{clusters, plugflow, rtd};
use crate::case::Case;
use crate::riser::{self, RiserReport};
use crate::simulation::Simulation;
use std::fmt::Write;
use std::path::Path;

pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("riser_analyses", analyses as CheckFn),
        ("riser_short", short as CheckFn),
        ("riser_trends", trends as CheckFn),
    ]
}

// ---------------------------------------------------------------------------
// 1. The analyses on synthetic input.

/// K_ov from an exponential profile over a non-uniform phi(z); clusters
/// drawn by hand; a homogeneous field; the closed-vessel dispersion response.
fn analyses(_ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    // (a) ln w = ln w0 - (K/U) Phi(z), Phi the trapezoid integral the fit uses,
    // phi(z) = 0.01 + 0.04 exp(-z / 0.3) (a dense bottom, a dilute top).
    let (u, k) = (5.95, 37.0);
    let z: Vec<f64> = (0..628).map(|i| (i as f64 + 0.5) * 0.0025).collect();
    let phi: Vec<f64> = z.iter().map(|z| 0.01 + 0.04 * (-z / 0.3).exp()).collect();
    let cum = plugflow::cumulative_phi(&z, &phi);
    let w: Vec<f64> = cum.iter().map(|c| 0.8 * (-k * c / u).exp()).collect();
    let fit = plugflow::fit_k_ov(&z, &phi, &w, u, 0.2, 1.45).ok_or("no fit")?;
    out.measured.push(Measured::against(
        "k_ov_exponential_profile",
        fit.k_ov,
        k,
        "the K_ov the profile was drawn with",
    ));
    // (b) Drawn clusters on a 20 x 20 projection, 2.5 mm cells, background
    // phi 0.01 and w 0.5: a 4 x 4 block at phi 0.3 with a 2 x 2 core at 0.5
    // and w 0.2 (a cluster: 100 mm2); a 4 x 4 block at phi 0.3 without a core
    // (rejected); a 2 x 2 block with a core (25 mm2 < 60 mm2, rejected).
    let (nx, nz, h) = (20usize, 20usize, 0.0025);
    let mut p3 = vec![0.01; nx * nz];
    let mut w3 = vec![0.5; nx * nz];
    let mut block = |i0: usize, k0: usize, n: usize, ph: f64, w: f64| {
        for k in k0..k0 + n {
            for i in i0..i0 + n {
                p3[i + nx * k] = ph;
                w3[i + nx * k] = w;
            }
        }
    };
    block(2, 2, 4, 0.3, 0.2);
    block(3, 3, 2, 0.5, 0.2);
    block(12, 2, 4, 0.3, 0.3);
    block(2, 12, 2, 0.5, 0.1);
    let proj = clusters::project(nx, 1, nz, h, h, &p3, &w3, None);
    let found = clusters::detect(&proj, &clusters::ClusterParams::default(), 0.0);
    out.measured.push(Measured::against(
        "drawn_cluster_count",
        found.len() as f64,
        1.0,
        "one of the three blocks passes both tests",
    ));
    let g = found.first().map(|c| c.gamma_cl).unwrap_or(f64::NAN);
    // Rows 2..5 hold the cluster; their bulk cells are the background (0.5)
    // and the coreless block (0.3): per row 12 cells at 0.5 and 4 at 0.3.
    let wbar = (12.0 * 0.5 + 4.0 * 0.3) / 16.0;
    out.measured
        .push(Measured::against("drawn_cluster_gamma", g, 0.2 / wbar, "w_cl / wbar by hand"));
    let a = found.first().map(|c| c.area).unwrap_or(f64::NAN);
    out.measured
        .push(Measured::against("drawn_cluster_area", a, 16.0 * h * h, "16 cells of 2.5 mm"));
    // (c) The same blocks in a homogeneous w field: gamma_cl = 1.
    let w_flat = vec![0.42; nx * nz];
    let proj = clusters::project(nx, 1, nz, h, h, &p3, &w_flat, None);
    let g1 = clusters::gamma_summary(&clusters::detect(&proj, &clusters::ClusterParams::default(), 0.0));
    out.measured
        .push(Measured::against("homogeneous_gamma", g1.mean, 1.0, "w the same everywhere"));
    // (d) The closed-vessel response at Pe = 20 sampled every 1e-4 of t_m.
    let (pe, t_m, l, eps) = (20.0, 0.5, 1.57, 0.98);
    let t: Vec<f64> = (0..=40_000).map(|i| i as f64 * 1e-4 * t_m).collect();
    let c: Vec<f64> = t.iter().map(|t| rtd::closed_vessel_e(t / t_m, pe)).collect();
    let m = rtd::moments(&t, &c).ok_or("no moments")?;
    let d = rtd::d_ax_closed(u, l, &m, eps).ok_or("no closed-vessel Peclet number")?;
    out.measured.push(Measured::against(
        "closed_vessel_d_ax",
        d,
        u / eps * l / pe,
        "D_ax = (U/eps) L / Pe of the response",
    ));
    Ok(out)
}

// ---------------------------------------------------------------------------
// 2. The short reduced riser.

/// The built-in reduced riser (`cases/riser_small.toml` under `repo`) cut
/// to 0.01 s (200 gas steps), analyses from 5 ms, a 2 ms tracer pulse at
/// 2 ms, gas and species budgets on: the short tier of the riser
/// (`riser/short` and `tests/riser.rs`).
pub fn short_riser(repo: &Path) -> Result<Simulation, String> {
    let mut text = std::fs::read_to_string(repo.join("cases/riser_small.toml")).map_err(e2s)?;
    for (from, to) in [
        ("duration = 0.15", "duration = 0.01"),
        ("[analysis]\nstart = 0.08", "[analysis]\nstart = 0.005"),
        ("start = 0.08\nwidth = 0.01", "start = 0.002\nwidth = 0.002"),
    ] {
        if !text.contains(from) {
            return Err(format!(
                "cases/riser_small.toml no longer holds {from:?}: update the short riser tier"
            ));
        }
        text = text.replacen(from, to, 1);
    }
    let mut case = Case::from_toml(&text, repo).map_err(e2s)?;
    case.gas.as_mut().ok_or("riser has gas")?.budgets = true;
    Simulation::new(case).map_err(e2s)
}

/// The short reduced riser's budgets.
fn short(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let root = ctx.dir.parent().and_then(Path::parent).ok_or("verification root")?;
    let mut sim = short_riser(root.parent().ok_or("repository root")?)?;
    let n = (sim.case.simulation.duration / sim.dt()).round() as usize;
    let (mut gas_res, mut sp_res): (f64, f64) = (0.0, 0.0);
    let mut pulse = 0;
    for _ in 0..n {
        sim.step().map_err(e2s)?;
        let b = sim.last_gas.as_ref().and_then(|i| i.budget.as_ref()).ok_or("no budget")?;
        gas_res = gas_res.max(b.relative);
        sp_res = b.species.iter().fold(sp_res, |m, s| m.max(s.relative));
        if let Some(crate::grid::PatchKind::Inflow { species, .. }) = sim.gas.as_ref().map(|g| &g.bc.patches[0].kind) {
            if species.get(1) == Some(&1.0) {
                pulse += 1;
            }
        }
    }
    let dem = sim.dem.as_ref().ok_or("riser has particles")?;
    let b = dem.solids_budget();
    let ins = dem.inserter.as_ref().ok_or("riser feeds particles")?;
    let expect = ins.rate() * sim.time;
    out_push(ctx, &sim)?;
    let mut out = CheckOutput::default();
    out.measured.push(Measured::value("solids_count_imbalance", b.imbalance as f64));
    out.measured.push(Measured::against(
        "fed_particles",
        b.inserted as f64,
        expect,
        "mass rate / particle mass x time",
    ));
    out.measured.push(Measured::value("insertions_deferred", b.deferred as f64));
    out.measured.push(Measured::value("gas_budget_rel_residual_max", gas_res));
    out.measured.push(Measured::value("species_budget_rel_residual_max", sp_res));
    out.measured
        .push(Measured::against("pulse_steps", pulse as f64, 40.0, "2 ms of 0.05 ms steps"));
    Ok(out)
}

/// Write the short run's riser report for the validation report's folder.
fn out_push(ctx: &CheckContext, sim: &Simulation) -> Result<(), String> {
    if let (Some(s), Some(d)) = (&sim.sampler, &sim.dem) {
        let r = riser::analyse(s, Some(d.solids_budget()));
        riser::write(&ctx.out.join("riser"), s, &r).map_err(e2s)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// 3. Trends on the reduced-riser scans (full tier).

/// Run one scan case of `verification/riser/` and analyse it.
fn scan_case(dir: &Path, out: &Path, name: &str) -> Result<RiserReport, String> {
    let path = dir.join(format!("{name}.toml"));
    let case = Case::from_file(&path).map_err(e2s)?;
    let mut sim = Simulation::new(case).map_err(e2s)?;
    let t0 = std::time::Instant::now();
    let (_, result) = sim.run(|_, _| {});
    result.map_err(|e| format!("{name}: {e}"))?;
    let s = sim.sampler.as_ref().ok_or("the scan cases have [analysis]")?;
    let mut r = riser::analyse(s, sim.dem.as_ref().map(|d| d.solids_budget()));
    r.wall_per_simulated_second = t0.elapsed().as_secs_f64() / sim.time.max(1e-30);
    riser::write(&out.join(name), s, &r).map_err(e2s)?;
    Ok(r)
}

/// Values with standard errors along a scan; counts the adjacent pairs whose
/// change has the wrong sign (`rising`: should rise) beyond the combined
/// standard errors, and the pairs whose change is resolved at all.
fn trend(v: &[(f64, f64)], rising: bool) -> (usize, usize) {
    let (mut wrong, mut resolved) = (0, 0);
    for p in v.windows(2) {
        let (d, se) = (p[1].0 - p[0].0, (p[0].1.powi(2) + p[1].1.powi(2)).sqrt());
        if d.abs() > se {
            resolved += 1;
            if (d > 0.0) != rising {
                wrong += 1;
            }
        }
    }
    (wrong, resolved)
}

fn trends(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let dir = ctx.dir.parent().ok_or("riser folder")?;
    let mut out = CheckOutput::default();
    let mut table = String::from("case,U,k_r,holdup,holdup_se,k_ov,k_ov_se,gamma_pf,gamma_cl,gamma_cl_se,clusters,kmt_dense,kmt_dense_se,kmt_dilute,kmt_dilute_se,dispersion_correction,wall_per_sim_s\n");
    let mut run = |name: &str| -> Result<RiserReport, String> {
        let r = scan_case(dir, ctx.out, name)?;
        let f = r.fit.map(|f| (f.k_ov, f.se)).unwrap_or((f64::NAN, f64::NAN));
        let _ = writeln!(
            table,
            "{name},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e}",
            r.u,
            r.k_r,
            r.holdup.mean,
            r.holdup.se,
            f.0,
            f.1,
            r.gamma_pf.unwrap_or(f64::NAN),
            r.clusters.gamma.mean,
            r.clusters.gamma.se,
            r.clusters.clusters,
            r.particles.k_mt[1].mean,
            r.particles.k_mt[1].se,
            r.particles.k_mt[2].mean,
            r.particles.k_mt[2].se,
            r.rtd.as_ref().map(|t| t.correction).unwrap_or(f64::NAN),
            r.wall_per_simulated_second
        );
        Ok(r)
    };
    let kov = |r: &RiserReport| r.fit.map(|f| (f.k_ov, f.se)).unwrap_or((f64::NAN, f64::NAN));
    let gpf = |r: &RiserReport| r.fit.map(|f| (f.k_ov / r.k_r, f.se / r.k_r)).unwrap_or((f64::NAN, f64::NAN));
    let gcl = |r: &RiserReport| (r.clusters.gamma.mean, r.clusters.gamma.se);
    let u_scan: Vec<RiserReport> = ["5.16", "5.55", "5.95", "6.35", "6.74"]
        .iter()
        .map(|u| run(&format!("small_U{u}_kr100")))
        .collect::<Result<_, _>>()?;
    let mut kr_scan: Vec<RiserReport> = Vec::new();
    for kr in ["10", "50", "100", "200", "400", "1000"] {
        if kr == "100" {
            kr_scan.push(u_scan[2].clone());
        } else {
            kr_scan.push(run(&format!("small_U5.95_kr{kr}"))?);
        }
    }
    let mut dil = Vec::new();
    for pct in ["10", "50", "90"] {
        dil.push((
            run(&format!("small_U5.55_kr100_active{pct}"))?,
            run(&format!("small_U5.55_kr{pct}"))?,
        ));
    }
    // The trend charts: K_ov and gamma_cl against U, gamma_pf against k_r.
    use crate::output::plot::{Plot, Series, Style};
    let xy = |rs: &[RiserReport], x: &dyn Fn(&RiserReport) -> f64, y: &dyn Fn(&RiserReport) -> (f64, f64)| {
        rs.iter().map(|r| (x(r), y(r).0)).collect::<Vec<_>>()
    };
    let charts = [
        (
            Plot::new("Reduced riser: K_ov against gas velocity (k_r = 100 1/s)", "U [m/s]", "K_ov [1/s]").with(Series::new(
                "cfddem",
                xy(&u_scan, &|r| r.u, &kov),
                Style::LineMarkers,
            )),
            "trend_k_ov_u.svg",
        ),
        (
            Plot::new("Reduced riser: gamma_cl against gas velocity", "U [m/s]", "mean gamma_cl [-]").with(Series::new(
                "cfddem",
                xy(&u_scan, &|r| r.u, &gcl),
                Style::LineMarkers,
            )),
            "trend_gamma_cl_u.svg",
        ),
        (
            Plot::new(
                "Reduced riser: gamma_pf against k_r (U = 5.95 m/s)",
                "k_r [1/s]",
                "gamma_pf = K_ov / k_r [-]",
            )
            .log_log()
            .with(Series::new("cfddem", xy(&kr_scan, &|r| r.k_r, &gpf), Style::LineMarkers)),
            "trend_gamma_pf_kr.svg",
        ),
    ];
    for (plot, name) in charts {
        let svg = ctx.out.join(name);
        plot.write(&svg).map_err(e2s)?;
        out.artifacts.push(svg);
    }
    let mut push = |name: &str, v: Vec<(f64, f64)>, rising: bool| {
        let (wrong, resolved) = trend(&v, rising);
        out.measured.push(Measured::value(format!("{name}_violations"), wrong as f64));
        out.measured
            .push(Measured::value(format!("{name}_resolved_pairs"), resolved as f64));
    };
    push("k_ov_rises_with_u", u_scan.iter().map(kov).collect(), true);
    push("gamma_pf_rises_with_u", u_scan.iter().map(gpf).collect(), true);
    push("gamma_cl_rises_with_u", u_scan.iter().map(gcl).collect(), true);
    push("gamma_pf_falls_with_kr", kr_scan.iter().map(gpf).collect(), false);
    push("gamma_cl_falls_with_kr", kr_scan.iter().map(gcl).collect(), false);
    // A lower active fraction raises gamma_cl: along 10, 50, 90 % it falls.
    push(
        "gamma_cl_falls_with_active_fraction",
        dil.iter().map(|d| gcl(&d.0)).collect(),
        false,
    );
    // 10 % active at k_r = 100 against all active at 10 (and 50, 90): the
    // largest difference in combined standard errors, K_ov and gamma_cl.
    let mut worst: f64 = 0.0;
    for (a, b) in &dil {
        for (x, y) in [(kov(a), kov(b)), (gcl(a), gcl(b))] {
            worst = worst.max((x.0 - y.0).abs() / (x.1.powi(2) + y.1.powi(2)).sqrt());
        }
    }
    out.measured.push(Measured::value("dilution_equivalence_max_sigma", worst));
    let all: Vec<&RiserReport> = u_scan
        .iter()
        .chain(kr_scan.iter())
        .chain(dil.iter().flat_map(|d| [&d.0, &d.1]))
        .collect();
    let corr = all
        .iter()
        .filter_map(|r| r.rtd.as_ref().map(|t| t.correction.abs()))
        .fold(f64::NAN, f64::max);
    out.measured.push(Measured::value("dispersion_correction_max", corr));
    let dense_wrong = all
        .iter()
        .filter(|r| {
            let (d, l) = (r.particles.k_mt[1], r.particles.k_mt[2]);
            d.mean - l.mean > (d.se.powi(2) + l.se.powi(2)).sqrt()
        })
        .count();
    out.measured
        .push(Measured::value("dense_kmt_above_dilute_cases", dense_wrong as f64));
    let path = ctx.out.join("riser_trends.csv");
    crate::output::write_atomic(&path, table.as_bytes()).map_err(e2s)?;
    out.artifacts.push(path);
    Ok(out)
}
