//! One full riser gas step (map, gas, forces, 10 DEM sub-steps, insertion
//! and outlets, the analyses' sampling) of the reference riser as the users
//! run it: `verification/riser/full_U5.95_kr100.toml` (28 x 5 x 628 cells,
//! the fixed bend, ozone and tracer, Beetstra drag, Gunn mass transfer),
//! loaded with the full-scale particle count of a developed riser, 25,000
//! mobile glass beads spread over the riser below the bend at 1 m/s
//! upwards (a synthetic load: a developed riser has them clustered, which
//! changes the contact count, not the coupling or gas cost much). The
//! analyses start at t = 0 so their sampling is timed too.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;

const LOAD: usize = 25_000;

fn riser() -> Simulation {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("verification/riser/full_U5.95_kr100.toml");
    let text = std::fs::read_to_string(&path).expect("full-scale riser case");
    let load = format!(
        "[[particles.init]]\nkind = \"lattice\"\nmin = [0.0, 0.0, 0.01]\nmax = [0.07, 0.006, 1.45]\nspacing = 1.7e-3\ndiameter = 0.85e-3\njitter = 0.5\ncount = {LOAD}\nvelocity = [0.0, 0.0, 1.0]\n\n# G_s X Y"
    );
    let text = text
        .replacen("# G_s X Y", &load, 1)
        .replace("[analysis]\nstart = 6.0", "[analysis]\nstart = 0.0");
    assert!(text.contains("count = 25000") && text.contains("start = 0.0"));
    let case = Case::from_toml(&text, path.parent().unwrap()).expect("riser case");
    Simulation::new(case).expect("riser simulation")
}

fn bench(c: &mut Criterion) {
    let mut sim = riser();
    let frozen = {
        let p = &sim.dem.as_ref().unwrap().particles;
        (0..p.len()).filter(|&i| p.is_frozen(i)).count()
    };
    assert_eq!(sim.dem.as_ref().unwrap().particles.len() - frozen, LOAD);
    // A few steps so that the flow is not at rest.
    for _ in 0..3 {
        sim.step().expect("step");
    }
    let mut g = c.benchmark_group("riser_full_scale_25k");
    g.sample_size(10);
    g.measurement_time(std::time::Duration::from_secs(10));
    g.bench_function("gas_step_with_10_dem_substeps", |b| b.iter(|| sim.step().expect("step")));
    g.finish();
    let s = sim.summary(0.0);
    let total: f64 = s.stages.iter().map(|x| x.1).sum();
    for (name, secs) in &s.stages {
        println!("stage {name}: {secs:.3} s ({:.1} %)", 100.0 * secs / total);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
