//! The coupling stages alone, for profilers: the case of
//! `benches/coupling_step.rs` (the riser grid, 50,000 beads), three coupled
//! steps so that the flow is not at rest, then `REPS` (default 10) rounds of
//! map and forces, timed.
//!
//! ```text
//! cargo build --release --example coupling_profile
//! RAYON_NUM_THREADS=1 REPS=10 valgrind --tool=callgrind \
//!     --toggle-collect='*Coupling*map*' --toggle-collect='*Coupling*forces*' \
//!     target/release/examples/coupling_profile
//! ```
//! counts the instructions of map and forces (13 calls: 3 steps and the
//! `REPS` rounds); divide by 13 and 50,000 for a particle's per gas step.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

fn main() {
    let case = Case::from_toml(include_str!("../benches/riser_50k.toml"), Path::new(".")).expect("riser case");
    let mut sim = Simulation::new(case).expect("riser simulation");
    for _ in 0..3 {
        sim.step().expect("step");
    }
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let t = std::time::Instant::now();
    for _ in 0..reps {
        let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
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
}
