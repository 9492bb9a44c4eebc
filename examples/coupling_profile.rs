//! The coupling stages alone, for profilers: the case of
//! `benches/coupling_step.rs` (the riser grid, 50,000 beads), three coupled
//! steps so that the flow is not at rest, then `REPS` (default 10) rounds of
//! map and forces, timed.
//!
//! ```text
//! cargo build --release --example coupling_profile
//! for r in 0 4; do RAYON_NUM_THREADS=1 REPS=$r valgrind --tool=callgrind \
//!     --callgrind-out-file=cg$r.out target/release/examples/coupling_profile; done
//! ```
//! counts the instructions of map and forces: the difference of the two
//! totals is four rounds; divide by 4 and 50,000 for a particle's per gas
//! step. (Collecting only `*Coupling*map*` and `*Coupling*forces*` with
//! `--toggle-collect` undercounts: the calls of the rounds are inlined into
//! `main` and escape the toggle.)
//!
//! It prints the time of each pass of the rounds per particle (the
//! coupling's stage timers, the summary's `coupling_stages`) and a
//! fingerprint of what the stages wrote (voidage, drag
//! coefficients, forces and sinks on the gas; fluid forces and diagnostics
//! of the particles) after one more coupled step: a rework of the coupling
//! that keeps every bit keeps it, for any thread count.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::hash::{Hash, Hasher};
use std::path::Path;

fn fingerprint(sim: &Simulation) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let (gas, dem, cp) = (sim.gas.as_ref().unwrap(), sim.dem.as_ref().unwrap(), sim.coupling.as_ref().unwrap());
    let mut put = |v: &[f64]| v.iter().for_each(|x| x.to_bits().hash(&mut h));
    put(&gas.eps);
    put(&gas.eps_next);
    for d in 0..3 {
        put(&gas.drag_coef[d]);
        put(&gas.force[d]);
        put(&gas.u[d]);
    }
    put(&gas.p);
    for s in &gas.species {
        put(&s.sink_coef);
        put(&s.w);
    }
    let vecs = |v: &[cfddem::closures::contact::Vec3]| v.iter().flat_map(|x| [x[0], x[1], x[2]]).collect::<Vec<f64>>();
    put(&vecs(&cp.f_drag));
    put(&vecs(&cp.f_pressure));
    put(&vecs(&dem.external_force));
    put(&cp.k_drag);
    put(&cp.diag.eps);
    put(&cp.diag.re);
    for s in 0..cp.diag.sh.len() {
        put(&cp.diag.sh[s]);
        put(&cp.diag.k_mt[s]);
        put(&cp.diag.w_p[s]);
        put(&cp.diag.consumed[s]);
    }
    put(&vecs(&dem.particles.x));
    put(&vecs(&dem.particles.v));
    h.finish()
}

fn main() {
    let case = Case::from_toml(include_str!("../benches/riser_50k.toml"), Path::new(".")).expect("riser case");
    let mut sim = Simulation::new(case).expect("riser simulation");
    for _ in 0..3 {
        sim.step().expect("step");
    }
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    sim.coupling.as_mut().unwrap().timers = Default::default();
    let t = std::time::Instant::now();
    for _ in 0..reps {
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
        // The particles do not move between rounds: without this the
        // map would keep every weight (frozen particles' shortcut).
        cp.forget_weights();
        cp.map(gas, dem).expect("map");
        cp.forces(gas, dem);
    }
    let n = sim.dem.as_ref().unwrap().particles.len();
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "map + forces: {:.2} ms per gas step, {:.0} ns per particle ({n} particles, {} threads)",
        per * 1e3,
        per * 1e9 / n as f64,
        rayon::current_num_threads()
    );
    if reps > 0 {
        // The passes of those rounds (the coupling's stage timers).
        let passes: Vec<String> = sim
            .coupling
            .as_ref()
            .unwrap()
            .timers
            .seconds()
            .iter()
            .map(|(k, v)| format!("{} {:.0}", k.trim_start_matches("coupling."), v / reps as f64 * 1e9 / n as f64))
            .collect();
        println!("  per pass, ns per particle: {}", passes.join(", "));
    }
    sim.step().expect("step");
    println!("fingerprint after one more coupled step: {:016x}", fingerprint(&sim));
    // A box periodic in x and y, narrow enough (2.5 kernel widths) that
    // kernels wrap around both: the paths of wrapped weights.
    let mut sim = Simulation::new(Case::from_toml(PERIODIC, Path::new(".")).expect("periodic case")).expect("periodic simulation");
    for _ in 0..4 {
        sim.step().expect("step");
    }
    println!("periodic box, 4 coupled steps: {:016x}", fingerprint(&sim));
}

const PERIODIC: &str = r#"
[simulation]
duration = 1.0
[particles]
dt = 5e-6
gravity = [0.0, 0.0, -9.81]
contact = { model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.96, e_t = 0.33, mu = 0.15 }
walls = [{ kind = "box", min = [0.0, 0.0, 0.0], max = [0.006, 0.005, 0.02] }]
[[particles.init]]
kind = "lattice"
min = [0.0, 0.0, 0.002]
max = [0.006, 0.005, 0.018]
spacing = 1.0e-3
diameter = 0.85e-3
jitter = 0.1
count = 300
velocity = [0.1, -0.05, 0.2]
[gas]
cells = [5, 4, 16]
extent = [0.006, 0.005, 0.02]
rho = 1.2
mu = 2e-5
dt = 5e-5
gravity = [0.0, 0.0, -9.81]
walls = { default = "no_slip", x_lo = "periodic", x_hi = "periodic", y_lo = "periodic", y_hi = "periodic" }
[[gas.species]]
name = "reactant"
d_ab = 1.6e-5
initial = 1.0
[[gas.patches]]
kind = "inflow"
name = "inlet"
side = "z_lo"
lo = [0.0, 0.0]
hi = [0.006, 0.005]
velocity = 1.0
species = { reactant = 1.0 }
[[gas.patches]]
kind = "outflow"
name = "outlet"
side = "z_hi"
lo = [0.0, 0.0]
hi = [0.006, 0.005]
pressure = 0.0
[coupling]
sub_steps = 10
kernel_half_width = 1.5
[[coupling.reactions]]
species = "reactant"
k_r = 100.0
"#;
