//! Work–precision of the reduced riser (issue 7, chart 6): K_ov, holdup and
//! mean gamma_cl against grid, time step and stiffness, with cost.
//!
//! ## The study (a documented choice)
//! The built-in default case `cases/riser_small.toml` (0.4 m high, the
//! reference's cross-section and cells) run for 1.0 s from empty, analyses
//! over 0.5–1.0 s (`DURATION`, `START`). The default's own window
//! (0.15 s, analyses from 0.08 s) is the riser's start-up: a first run of
//! this study over it (2026-12-15) found no plug-flow fit at all (R2 0.09 to
//! 0.11, a negative K_ov: the solids had not yet filled the fit window) and
//! the same holdup to 7 digits for every setting (all the solids fed were
//! still inside), so the window was lengthened to where the 2 s run of
//! `verification/riser/RESULTS.md` is steady (from about 0.5 s). Each run
//! changes one axis from that reference, towards the cheaper side:
//! - **grid**: cells 5 mm (14 x 5 x 80 in x, y, z; y keeps its 5 cells
//!   across the 6 mm depth) and the reference 2.5 mm (28 x 5 x 160).
//! - **time step**: gas step 1e-4 s with twice the DEM sub-steps (the DEM
//!   step, t_c/10, unchanged; `cfl_max` raised to 6 since the turn into the
//!   outlet reaches CFL ~3 there) and the reference 5e-5 s.
//! - **stiffness**: k_n = 400 N/m (particle and wall contacts; the DEM step
//!   doubled with t_c, dt = t_c/10 = 1e-5 s, and half the sub-steps so that
//!   the gas step stays) and the reference 1600 N/m.
//!
//! The reference is each axis's finest, and the cheapest setting whose K_ov
//! and holdup lie within 5 % of it is named. Settings finer than the
//! reference (a 1.25 mm grid: about 8 times its cost; a 2.5e-5 s gas step or
//! k_n = 6400 N/m: about twice) would show how far the default itself is
//! from convergence; they are beyond the session budget this study was
//! sized for (the 4 runs took 2 h 14 min on 2 cores, 2026-12-15: the
//! reduced riser's gas is below the parallel threshold and runs on one
//! thread) and are left
//! open. The reduced riser never forms clusters (phi stays below the 0.2
//! threshold; RESULTS.md), so the mean gamma_cl is NaN and its cluster
//! count is recorded beside it.
//!
//! Each finished run appends its row to `wp_riser_runs.csv` at once, so a
//! study stopped part-way keeps the runs it finished.

use super::work_precision::{timed, Study};
use super::{CheckContext, CheckOutput, Measured};
use crate::case::Case;
use crate::riser::{self, RiserReport};
use crate::simulation::Simulation;
use std::fmt::Write;
use std::path::Path;

pub fn checks() -> Vec<(&'static str, super::registry::CheckFn)> {
    vec![("stability_wp_riser", wp_riser as super::registry::CheckFn)]
}

/// One run of the study: an axis, its setting label and the edits to the
/// default case (a TOML path and a value).
struct Setting {
    axis: &'static str,
    label: &'static str,
    edits: Vec<(&'static str, toml::Value)>,
}

/// Simulated time of every run, s.
const DURATION: f64 = 1.0;
/// Start of the analyses, s.
const START: f64 = 0.5;

fn settings() -> Vec<Setting> {
    use toml::Value as V;
    let cells = |x: i64, z: i64| V::Array(vec![V::Integer(x), V::Integer(5), V::Integer(z)]);
    let stiff = |k: f64, dt: f64, sub: i64| {
        vec![
            ("particles.contact.k_n", V::Float(k)),
            ("particles.wall_contact.k_n", V::Float(k)),
            ("particles.dt", V::Float(dt)),
            ("coupling.sub_steps", V::Integer(sub)),
        ]
    };
    vec![
        Setting {
            axis: "grid",
            label: "h=5mm",
            edits: vec![("gas.cells", cells(14, 80))],
        },
        Setting {
            axis: "grid",
            label: "h=2.5mm",
            edits: vec![],
        },
        Setting {
            axis: "gas dt",
            label: "dt=1e-4",
            edits: vec![
                ("gas.dt", V::Float(1e-4)),
                ("coupling.sub_steps", V::Integer(20)),
                ("gas.cfl_max", V::Float(6.0)),
            ],
        },
        Setting {
            axis: "gas dt",
            label: "dt=5e-5",
            edits: vec![],
        },
        Setting {
            axis: "stiffness",
            label: "k=400",
            edits: stiff(400.0, 1e-5, 5),
        },
        Setting {
            axis: "stiffness",
            label: "k=1600",
            edits: vec![],
        },
    ]
}

/// Set `path` (dotted keys) in `doc` to `value`; the key must exist.
fn set(doc: &mut toml::Value, path: &str, value: toml::Value) -> Result<(), String> {
    let mut at = doc;
    let keys: Vec<&str> = path.split('.').collect();
    for k in &keys[..keys.len() - 1] {
        at = at.get_mut(*k).ok_or_else(|| format!("the default case has no {path}"))?;
    }
    let last = keys[keys.len() - 1];
    let table = at.as_table_mut().ok_or_else(|| format!("{path}: not a table"))?;
    if !table.contains_key(last) {
        return Err(format!("the default case has no {path}"));
    }
    table.insert(last.to_string(), value);
    Ok(())
}

/// Run the default case with `edits`; the report and the wall time.
fn run(repo: &Path, edits: &[(&str, toml::Value)], out: &Path) -> Result<RiserReport, String> {
    let text = std::fs::read_to_string(repo.join("cases/riser_small.toml")).map_err(|e| e.to_string())?;
    let mut doc: toml::Value = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    set(&mut doc, "simulation.duration", toml::Value::Float(DURATION))?;
    set(&mut doc, "analysis.start", toml::Value::Float(START))?;
    for (path, v) in edits {
        set(&mut doc, path, v.clone())?;
    }
    let text = toml::to_string(&doc).map_err(|e| e.to_string())?;
    let case = Case::from_toml(&text, repo).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(case).map_err(|e| e.to_string())?;
    let (_, result) = sim.run(|_, _| {});
    result.map_err(|e| e.to_string())?;
    let s = sim.sampler.as_ref().ok_or("the default case has [analysis]")?;
    let r = riser::analyse(s, sim.dem.as_ref().map(|d| d.solids_budget()));
    riser::write(out, s, &r).map_err(|e| e.to_string())?;
    Ok(r)
}

/// Relative difference of `a` from `b`.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Plug-flow K_ov of a report, 1/s (NaN without a fit).
fn kov(r: &RiserReport) -> f64 {
    r.fit.map(|f| f.k_ov).unwrap_or(f64::NAN)
}

/// Header of the study's CSV tables.
const HEADER: &str = "axis,setting,cost_s,k_ov,k_ov_se,k_ov_r2,holdup,holdup_se,gamma_cl,clusters,dp\n";

/// One CSV row: a run's setting, cost (s) and results.
fn row(axis: &str, label: &str, cost: f64, r: &RiserReport) -> String {
    format!(
        "{axis},{label},{cost:.3},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e}\n",
        kov(r),
        r.fit.map(|f| f.se).unwrap_or(f64::NAN),
        r.fit.map(|f| f.r2).unwrap_or(f64::NAN),
        r.holdup.mean,
        r.holdup.se,
        r.clusters.gamma.mean,
        r.clusters.clusters,
        r.dp.mean
    )
}

fn wp_riser(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let root = ctx.dir.parent().and_then(Path::parent).ok_or("verification root")?;
    let repo = root.parent().ok_or("repository root")?;
    std::fs::create_dir_all(ctx.out).map_err(|e| e.to_string())?;
    let progress = ctx.out.join("wp_riser_runs.csv");
    let mut done = String::from(HEADER);
    let mut runs: Vec<(Setting, RiserReport, f64)> = Vec::new();
    let mut reference: Option<(RiserReport, f64)> = None;
    for s in settings() {
        // The reference setting appears on every axis: run it once.
        let (r, cost) = match (&reference, s.edits.is_empty()) {
            (Some((r, c)), true) => (r.clone(), *c),
            _ => {
                let dir = ctx.out.join(format!("{}_{}", s.axis.replace(' ', "_"), s.label));
                let (r, cost) = timed(1, || run(repo, &s.edits, &dir))?;
                done.push_str(&row(s.axis, s.label, cost, &r));
                crate::output::write_atomic(&progress, done.as_bytes()).map_err(|e| e.to_string())?;
                if s.edits.is_empty() {
                    reference = Some((r.clone(), cost));
                }
                (r, cost)
            }
        };
        runs.push((s, r, cost));
    }
    let mut k_study = Study::new("Reduced riser: K_ov against cost", "|K_ov - finest| / finest");
    let mut h_study = Study::new("Reduced riser: holdup against cost", "|holdup - finest| / finest");
    let mut table = String::from(HEADER);
    let mut out = CheckOutput::default();
    let mut cheapest = String::new();
    for axis in ["grid", "gas dt", "stiffness"] {
        let on: Vec<&(Setting, RiserReport, f64)> = runs.iter().filter(|r| r.0.axis == axis).collect();
        // The finest: the smallest grid, step or the stiffest contact, the
        // last entry of the axis by construction of `settings()`.
        let fine = on.last().ok_or("an axis without settings")?;
        let (k0, h0) = (kov(&fine.1), fine.1.holdup.mean);
        let tag = axis.replace(' ', "_");
        let mut best: Option<(&str, f64)> = None;
        for (i, (s, r, cost)) in on.iter().map(|x| (&x.0, &x.1, x.2)).enumerate() {
            let (ek, eh) = (rel(kov(r), k0), rel(r.holdup.mean, h0));
            // The finest itself (zero difference) has no place on a log
            // axis; it stays in the CSV.
            k_study.push(axis, s.label, cost, ek);
            h_study.push(axis, s.label, cost, eh);
            table.push_str(&row(axis, s.label, cost, r));
            if ek <= 0.05 && eh <= 0.05 && best.is_none_or(|b| cost < b.1) {
                best = Some((s.label, cost));
            }
            // The coarser setting against the finest: how much halving the
            // resolution moves the answer, a bound on the finest's own
            // discretisation error for a convergent method.
            if i + 1 < on.len() {
                out.measured.push(Measured::value(format!("k_ov_coarse_vs_finest_{tag}"), ek));
                out.measured.push(Measured::value(format!("holdup_coarse_vs_finest_{tag}"), eh));
            }
        }
        out.measured.push(Measured::value(
            format!("finest_fit_r2_{tag}"),
            fine.1.fit.map(|f| f.r2).unwrap_or(f64::NAN),
        ));
        let (label, cost) = best.ok_or("the finest setting is always within 5 % of itself")?;
        let _ = writeln!(
            cheapest,
            "{axis}: cheapest within 5 % of the finest ({}): {label}, {:.2} of the finest's cost",
            fine.0.label,
            cost / fine.2
        );
    }
    let path = ctx.out.join("wp_riser.csv");
    crate::output::write_atomic(&path, table.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    out.artifacts.push(progress);
    let path = ctx.out.join("wp_riser_cheapest.txt");
    crate::output::write_atomic(&path, cheapest.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    out.artifacts.extend(k_study.write(ctx.out, "wp_riser_k_ov")?);
    out.artifacts.extend(h_study.write(ctx.out, "wp_riser_holdup")?);
    Ok(out)
}
