//! The riser's short deterministic tier: the built-in reduced riser
//! (`cases/riser_small.toml`) for 200 gas steps (0.01 s) with the analyses
//! switched on from 5 ms. It checks what must hold exactly at any length —
//! the solids count, the feed rate, the gas and species mass budgets, the
//! tracer pulse timing — and snapshots a rounded summary with insta, so any
//! change of the riser's results shows up in review. The long runs that the
//! trends need are `cfddem verify --full riser` (see verification/riser/).

use cfddem::simulation::Simulation;
use serde::Serialize;
use std::path::Path;

fn short_riser() -> Simulation {
    cfddem::verify::riser::short_riser(Path::new(env!("CARGO_MANIFEST_DIR"))).expect("short riser builds")
}

/// Significant digits, for a snapshot that survives round-off.
fn sig(x: f64, n: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let e = x.abs().log10().floor() as i32;
    let f = 10f64.powi(n - 1 - e);
    (x * f).round() / f
}

#[derive(Serialize)]
struct Rounded {
    frozen_bend: usize,
    inserted: u64,
    held: u64,
    removed: u64,
    holdup: f64,
    dp_pa: f64,
    gas_steps: u64,
    clusters: usize,
    phi_row_max: f64,
    mean_re_p: f64,
    mean_k_mt: f64,
}

#[test]
fn short_riser_counts_and_budgets_close() {
    let mut sim = short_riser();
    let frozen = {
        let p = &sim.dem.as_ref().unwrap().particles;
        (0..p.len()).filter(|&i| p.is_frozen(i)).count()
    };
    let n = (sim.case.simulation.duration / sim.dt()).round() as usize;
    let mut worst_gas: f64 = 0.0;
    let mut worst_species: f64 = 0.0;
    let mut pulse_steps = 0;
    for _ in 0..n {
        sim.step().expect("step");
        let b = sim
            .last_gas
            .as_ref()
            .and_then(|i| i.budget.as_ref())
            .expect("budgets were asked for");
        worst_gas = worst_gas.max(b.relative);
        for s in &b.species {
            worst_species = worst_species.max(s.relative);
        }
        let g = sim.gas.as_ref().unwrap();
        if let cfddem::grid::PatchKind::Inflow { species, .. } = &g.bc.patches[0].kind {
            if species[1] == 1.0 {
                pulse_steps += 1;
            }
        }
    }
    // The gas mass closes to the pressure tolerance, the species to theirs.
    assert!(worst_gas < 1e-8, "gas budget {worst_gas:e}");
    assert!(worst_species < 1e-6, "species budget {worst_species:e}");
    // The pulse: 2 ms at 0.05 ms steps is 40 steps.
    assert_eq!(pulse_steps, 40, "pulse steps");
    let dem = sim.dem.as_ref().unwrap();
    let b = dem.solids_budget();
    assert_eq!(b.imbalance, 0, "{b:?}");
    let ins = dem.inserter.as_ref().unwrap();
    // 0.01344 kg/s for 0.01 s, in particles of 0.85 mm.
    let expect = ins.rate() * sim.gas.as_ref().unwrap().time;
    assert!((b.inserted as f64 - expect).abs() <= 1.0, "inserted {} vs {expect}", b.inserted);
    assert_eq!(b.deferred, 0);
    let s = sim.sampler.as_ref().unwrap();
    let r = cfddem::riser::analyse(s, Some(b.clone()));
    assert_eq!(r.solids.as_ref().unwrap().imbalance, 0);
    // No solids have reached the outlet after 0.01 s: the report says that,
    // not that a series of zeros is "not statistically steady".
    let outlet: Vec<&String> = r.warnings.iter().filter(|w| w.contains("outlet solids flux")).collect();
    assert_eq!(outlet.len(), 1, "{:?}", r.warnings);
    assert!(outlet[0].contains("no solids have left through the outlet yet"), "{}", outlet[0]);
    // The rounded summary: any change of the riser's numbers shows up here.
    let phi_max = r.profiles.iter().filter(|p| p.z < s.z_outlet).map(|p| p.phi).fold(0.0, f64::max);
    let rounded = Rounded {
        frozen_bend: frozen,
        inserted: b.inserted,
        held: b.held,
        removed: b.removed[0].1,
        holdup: sig(r.holdup.mean, 4),
        dp_pa: sig(r.dp.mean, 4),
        gas_steps: sim.gas_steps,
        clusters: r.clusters.clusters,
        phi_row_max: sig(phi_max, 4),
        mean_re_p: sig(r.particles.re[0].mean, 4),
        mean_k_mt: sig(r.particles.k_mt[0].mean, 4),
    };
    insta::assert_json_snapshot!("short_riser", rounded);
}
