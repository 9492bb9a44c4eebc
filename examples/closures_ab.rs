//! The closures pass (drag and first species' sink) batched on
//! `closures::math` against the libm pass it replaced, alternating round by
//! round in one process on the case of `benches/coupling_step.rs` (the
//! riser grid, 50,000 beads):
//!
//! ```text
//! RAYON_NUM_THREADS=1 REPS=60 cargo run --release --features closures_ab --example closures_ab
//! ```
//!
//! Each round runs map (weights, closures, deposit) and forces once, the
//! two passes in turn (which goes first alternates); the medians of the
//! closures stage's timer per particle, and their ratio.

use cfddem::case::Case;
use cfddem::coupling::closures_ab::LIBM;
use cfddem::simulation::Simulation;
use std::path::Path;
use std::sync::atomic::Ordering;

fn main() {
    let case = Case::from_toml(include_str!("../benches/riser_50k.toml"), Path::new(".")).expect("riser case");
    let mut sim = Simulation::new(case).expect("riser simulation");
    for _ in 0..3 {
        sim.step().expect("step");
    }
    let reps: usize = std::env::var("REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(40);
    let n = sim.dem.as_ref().unwrap().particles.len() as f64;
    let mut t = [Vec::new(), Vec::new()];
    for r in 0..reps {
        for libm in [r % 2 == 1, r % 2 == 0] {
            LIBM.store(libm, Ordering::Relaxed);
            let (cp, gas, dem) = (sim.coupling.as_mut().unwrap(), sim.gas.as_mut().unwrap(), sim.dem.as_mut().unwrap());
            cp.timers = Default::default();
            cp.map(gas, dem).expect("map");
            let secs = cp.timers.seconds();
            let c = secs.iter().find(|x| x.0 == "coupling.closures").expect("closures timer").1;
            t[libm as usize].push(c);
            cp.forces(gas, dem);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2] * 1e9 / n
    };
    let (new, old) = (median(&mut t[0]), median(&mut t[1]));
    println!(
        "closures pass, median ns per particle over {reps} rounds ({} threads): batched {new:.1}, libm {old:.1}, ratio {:.3}",
        rayon::current_num_threads(),
        new / old
    );
}
