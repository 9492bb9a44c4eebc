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
    let text = format!(
        r#"
[simulation]
duration = 1.0
[particles]
dt = 5e-6
gravity = [0.0, 0.0, -9.81]
contact = {{ model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.96, e_t = 0.33, mu = 0.15 }}
wall_contact = {{ model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.86, e_t = 0.33, mu = 0.15 }}
walls = [{{ kind = "box", min = [0.0, 0.0, 0.0], max = [0.07, 0.006, 1.57] }}]
[[particles.init]]
kind = "lattice"
min = [0.0, 0.0, 0.0]
max = [0.07, 0.006, 1.57]
spacing = 2.0e-3
diameter = 0.85e-3
jitter = 0.5
count = {n}
velocity = [0.0, 0.0, 1.0]
[gas]
cells = [28, 5, 628]
extent = [0.07, 0.006, 1.57]
rho = 1.2
mu = 2e-5
dt = 5e-5
gravity = [0.0, 0.0, -9.81]
walls = {{ default = "no_slip" }}
[[gas.species]]
name = "reactant"
d_ab = 1.6e-5
initial = 1.0
[[gas.patches]]
kind = "inflow"
name = "inlet"
side = "z_lo"
lo = [0.0, 0.0]
hi = [0.07, 0.006]
velocity = 5.95
species = {{ reactant = 1.0 }}
[[gas.patches]]
kind = "outflow"
name = "outlet"
side = "x_lo"
lo = [0.0, 1.5]
hi = [0.006, 1.57]
pressure = 0.0
[coupling]
sub_steps = 10
kernel_half_width = 1.5
[[coupling.reactions]]
species = "reactant"
k_r = 100.0
"#
    );
    let case = Case::from_toml(&text, Path::new(".")).expect("riser case");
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
            cp.map(gas, dem).expect("map");
            cp.forces(gas, dem);
        })
    });
    g.bench_function("coupled_step_with_10_dem_substeps", |b| b.iter(|| sim.step().expect("step")));
    g.finish();
    let s = sim.summary(0.0);
    let stage = |n: &str| s.stages.iter().filter(|x| x.0 == n).map(|x| x.1).sum::<f64>();
    for (name, secs) in &s.stages {
        println!("stage {name}: {secs:.3} s");
    }
    // The issue's figures: the coupling's share of a coupled step against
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
