//! Cross-check of the reduced riser against OpenFOAM v1912 `DPMFoam`
//! (reference/openfoam/riser_small_dpm/, README section "riser_small_dpm").
//!
//! Runs `reference/openfoam/riser_small_dpm/cfddem.toml` from an empty
//! riser to the reference's end time with its averaging start (read from
//! the reference's `stats.json`: 0.6 s from 0.3 s for the committed run,
//! about 7 minutes on one core; 1.0 s from 0.7 s for the run continued in
//! `to1.0/`, about 15 minutes) and compares with the committed DPMFoam
//! results `stats.json` and `profiles.csv`: the solids holdup, the
//! pressure drop (bottom cell row to row k = 130, just below the outlet),
//! the outlet solids flux and the axial solids-fraction profile in 8 zones
//! of 0.05 m. Each passes when
//!
//! ```text
//! |cfddem - dpmfoam| <= K_SE * sqrt(se_cfddem^2 + se_dpmfoam^2) + allowance
//! ```
//!
//! with the allowances below for the model differences that remain (README:
//! void fraction mapping, drag form with or without the particle pressure
//! force, contact damping, injection positions, collision sub-cycling).
//! cfddem's profile has no standard error of its own: it is taken equal to
//! the DPMFoam zone's (stated in the table).
//!
//! `cargo test --release --test dpmfoam_riser -- --ignored --nocapture` runs
//! both; add `--exact riser_small_against_dpmfoam` (or `..._to_1s`) for one.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

/// Multiple of the combined standard errors.
const K_SE: f64 = 3.0;
/// Model-difference allowances: relative to the DPMFoam value, plus an
/// absolute part.
const HOLDUP_ALLOW: (f64, f64) = (0.20, 0.0);
const DP_ALLOW: (f64, f64) = (0.20, 2.0); // Pa
const FLUX_ALLOW: (f64, f64) = (0.30, 0.5); // kg/(m2 s)
const PROFILE_ALLOW: (f64, f64) = (0.25, 0.002);
/// Rows per profile zone (20 rows of 2.5 mm = 0.05 m).
const ZONE_ROWS: usize = 20;

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut v = v;
    for p in path {
        v = &v[*p];
    }
    v.as_f64().unwrap_or(f64::NAN)
}

struct Row {
    name: String,
    cf: (f64, f64),
    of: (f64, f64),
    tol: f64,
}

impl Row {
    fn new(name: &str, cf: (f64, f64), of: (f64, f64), allow: (f64, f64)) -> Row {
        let se = |s: f64| if s.is_finite() { s } else { 0.0 };
        let tol = K_SE * (se(cf.1).powi(2) + se(of.1).powi(2)).sqrt() + allow.0 * of.0.abs() + allow.1;
        Row {
            name: name.into(),
            cf,
            of,
            tol,
        }
    }
    fn pass(&self) -> bool {
        (self.cf.0 - self.of.0).abs() <= self.tol
    }
}

#[test]
#[ignore = "runs cfddem for 0.6 s of the riser (about 7 minutes); needs the DPMFoam reference files"]
fn riser_small_against_dpmfoam() {
    compare(
        "reference/openfoam/riser_small_dpm",
        "reference/openfoam/riser_small_dpm/run.sh (OpenFOAM v1912, serial, about 75 min to 0.6 s)",
    );
}

/// The same comparison over 0.7-1.0 s, against the DPMFoam run continued to
/// 1.0 s (reference/openfoam/README.md, "Continued to 1.0 s").
#[test]
#[ignore = "runs cfddem for 1.0 s of the riser (about 15 minutes); needs the DPMFoam reference files"]
fn riser_small_against_dpmfoam_to_1s() {
    compare(
        "reference/openfoam/riser_small_dpm/to1.0",
        "reference/openfoam/riser_small_dpm/run.sh, then RESUME=1 END_TIME=1.0 AVG_START=0.7 \
         OUT=reference/openfoam/riser_small_dpm/to1.0 with the same script (about 3 CPU hours in all)",
    );
}

/// Run `riser_small_dpm/cfddem.toml` to the reference's end time with its
/// averaging start (both from the reference's `stats.json`), one thread, and
/// compare with the reference files in `rel` (from the crate root).
fn compare(rel: &str, how: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join(rel);
    let stats_p = dir.join("stats.json");
    let prof_p = dir.join("profiles.csv");
    if !stats_p.exists() || !prof_p.exists() {
        panic!(
            "the DPMFoam reference files {} and {} are missing: produce them with {how}",
            stats_p.display(),
            prof_p.display()
        );
    }
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats_p).unwrap()).expect("stats.json");
    let prof: Vec<(f64, f64, f64)> = std::fs::read_to_string(&prof_p)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
            (c[0], c[1], c[2])
        })
        .collect();

    let mut case = Case::from_file(&root.join("reference/openfoam/riser_small_dpm/cfddem.toml")).expect("case parses");
    // The reference's window (the case file's own: 0.6 s, from 0.3 s).
    case.simulation.duration = num(&stats, &["end"]);
    case.analysis.as_mut().expect("the case has an [analysis] section").start = num(&stats, &["avg_start"]);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let t0 = std::time::Instant::now();
    let report = pool.install(|| {
        let mut sim = Simulation::new(case).expect("builds");
        let (_summary, res) = sim.run(|_, _| {});
        res.expect("run");
        cfddem::riser::analyse(sim.sampler.as_ref().unwrap(), None)
    });
    println!(
        "cfddem: {:.4} s simulated, averages from {:.4} s, wall {:.1} s (1 thread)",
        report.end,
        report.start,
        t0.elapsed().as_secs_f64()
    );
    for w in &report.warnings {
        println!("cfddem {w}");
    }
    assert!(
        (num(&stats, &["avg_start"]) - report.start).abs() < 1e-9,
        "averaging windows differ"
    );
    assert!((num(&stats, &["end"]) - report.end).abs() < 1e-6, "simulated times differ");

    let mut rows = vec![
        Row::new(
            "holdup (-)",
            (report.holdup.mean, report.holdup.se),
            (num(&stats, &["holdup", "mean"]), num(&stats, &["holdup", "se"])),
            HOLDUP_ALLOW,
        ),
        Row::new(
            "dp bottom..row130 (Pa)",
            (report.dp.mean, report.dp.se),
            (num(&stats, &["dp_Pa", "mean"]), num(&stats, &["dp_Pa", "se"])),
            DP_ALLOW,
        ),
        Row::new(
            "outlet flux (kg/m2s)",
            (report.outlet_flux.mean, report.outlet_flux.se),
            (
                num(&stats, &["outlet_flux_kg_m2s", "mean"]),
                num(&stats, &["outlet_flux_kg_m2s", "se"]),
            ),
            FLUX_ALLOW,
        ),
    ];
    assert_eq!(report.profiles.len(), prof.len(), "profile rows");
    for (zi, zone) in prof.chunks(ZONE_ROWS).enumerate() {
        let k0 = zi * ZONE_ROWS;
        let n = zone.len() as f64;
        let of = zone.iter().map(|r| r.1).sum::<f64>() / n;
        // zone se: the mean of the row se's (rows fully correlated: conservative)
        let of_se = zone.iter().map(|r| r.2).sum::<f64>() / n;
        let cf = report.profiles[k0..k0 + zone.len()].iter().map(|r| r.phi).sum::<f64>() / n;
        let (z0, z1) = (zone[0].0 - 0.00125, zone[zone.len() - 1].0 + 0.00125);
        rows.push(Row::new(
            &format!("phi z {z0:.3}..{z1:.3} m"),
            (cf, of_se),
            (of, of_se),
            PROFILE_ALLOW,
        ));
    }
    println!(
        "{:<26} {:>22} {:>22} {:>11} {:>10}  result   (tol = {K_SE} x combined se + allowance)",
        "quantity", "cfddem mean ± se", "DPMFoam mean ± se", "difference", "tolerance"
    );
    for r in &rows {
        println!(
            "{:<26} {:>11.4e} ± {:<8.2e} {:>11.4e} ± {:<8.2e} {:>11.3e} {:>10.3e}  {}",
            r.name,
            r.cf.0,
            r.cf.1,
            r.of.0,
            r.of.1,
            r.cf.0 - r.of.0,
            r.tol,
            if r.pass() { "pass" } else { "FAIL" }
        );
    }
    println!("(cfddem's profile se is taken equal to DPMFoam's zone se)");
    let failed: Vec<&str> = rows.iter().filter(|r| !r.pass()).map(|r| r.name.as_str()).collect();
    assert!(failed.is_empty(), "outside the tolerance: {failed:?}");
}
