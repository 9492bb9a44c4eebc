//! One coupled gas step on the riser grid (28 x 5 x 628 cells, 0.07 x 0.006 x
//! 1.57 m) with 50,000 glass particles (0.85 mm), Beetstra drag, Gunn mass
//! transfer, a reacting species: the coupling stages alone (map: weights,
//! voidage, drag coefficients, species sinks; forces: interpolation back) and
//! the whole coupled step (map, gas, forces, 10 DEM sub-steps).

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;

fn riser(n: usize) -> Simulation {
    assert_eq!(n, 50_000, "benches/riser_50k.toml holds 50,000 beads");
    let text = include_str!("riser_50k.toml");
    let case = Case::from_toml(text, Path::new(".")).expect("riser case");
    Simulation::new(case).expect("riser simulation")
}

fn bench(c: &mut Criterion) {
    let mut sim = riser(50_000);
    assert_eq!(sim.dem.as_ref().unwrap().particles.len(), 50_000);
    // A few steps so that the flow is not at rest.
    for _ in 0..3 {
        sim.step().expect("step");
    }
    let mut g = c.benchmark_group("coupling_riser_50k");
    g.sample_size(10);
    g.measurement_time(std::time::Duration::from_secs(8));
    g.bench_function("coupling_stages_map_and_forces", |b| {
        b.iter(|| {
            let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
            // The particles do not move between rounds: without this the
            // map would keep every weight (frozen particles' shortcut).
            cp.forget_weights();
            cp.map(gas, dem).expect("map");
            cp.forces(gas, dem);
        })
    });
    // The passes from here on: those of the coupled steps, as the stages.
    sim.coupling.as_mut().unwrap().timers = Default::default();
    g.bench_function("coupled_step_with_10_dem_substeps", |b| b.iter(|| sim.step().expect("step")));
    g.finish();
    let s = sim.summary(0.0);
    let stage = |n: &str| s.stages.iter().filter(|x| x.0 == n).map(|x| x.1).sum::<f64>();
    for (name, secs) in &s.stages {
        println!("stage {name}: {secs:.3} s");
    }
    // The passes of the coupling stages over the benchmark's coupled steps
    // (parts of coupling_map and coupling_forces, less the first three steps).
    for (name, secs) in &s.coupling_stages {
        println!("pass {name}: {secs:.3} s");
    }
    // The figures: the coupling's share of a coupled step against
    // the DEM's and the gas's, and its cost per particle per gas step.
    let steps = sim.gas.as_ref().unwrap().steps as f64;
    let coupling = stage("coupling_map") + stage("coupling_forces");
    let dem = stage("integration") + stage("neighbour") + stage("contacts");
    let gas = stage("gas");
    let total = coupling + dem + gas;
    println!(
        "shares of the coupled steps: coupling {:.1} %, DEM {:.1} %, gas {:.1} %; coupling per particle per gas step {:.0} ns ({} gas steps, {} threads)",
        100.0 * coupling / total,
        100.0 * dem / total,
        100.0 * gas / total,
        1e9 * coupling / steps / 50_000.0,
        steps,
        rayon::current_num_threads()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
