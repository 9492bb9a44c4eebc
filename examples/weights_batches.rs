//! The kernel weights of the riser case (`benches/riser_50k.toml`: 50,000
//! beads on the 28 x 5 x 628 grid) filled row by row (`RowMut::set`) and in
//! batches of `LANES` (`RowsMut::set`, what the coupling uses), alternating
//! in one process so that both see the same drift of a shared host:
//!
//! ```text
//! STEPS=3 RAYON_NUM_THREADS=1 cargo run --release --example weights_batches
//! ```
//!
//! prints the median time of each per particle over 30 alternations, their
//! ratio, and whether the two tables hold the same bits (they must). `STEPS`
//! coupled steps are run first (default 3), so that the particles are in the
//! order the DEM's re-sort leaves them.

use cfddem::case::Case;
use cfddem::coupling::kernel::{for_each_weight, Axis, WeightTable, LANES};
use cfddem::simulation::Simulation;
use rayon::prelude::*;
use std::path::Path;

fn main() {
    let case = Case::from_toml(include_str!("../benches/riser_50k.toml"), Path::new(".")).expect("riser case");
    let mut sim = Simulation::new(case).expect("riser simulation");
    let steps: usize = std::env::var("STEPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    for _ in 0..steps {
        sim.step().expect("step");
    }
    let g = &sim.gas.as_ref().unwrap().grid;
    let p = &sim.dem.as_ref().unwrap().particles;
    let axes: [Axis; 3] = std::array::from_fn(|d| Axis {
        x0: g.origin[d],
        h: g.h[d],
        n: g.n[d],
        periodic: false,
    });
    // The case's kernel: half-width 1.5 diameters.
    let half = |i: usize| Some(1.5 * 2.0 * p.radius[i]);
    let n = p.len();
    let table = || {
        let mut t = WeightTable::new(&axes, Some(1.5 * 2.0 * p.max_radius()));
        t.resize(n);
        t
    };
    let (mut one, mut batched) = (table(), table());
    let (mut t_one, mut t_batched) = (Vec::new(), Vec::new());
    for _ in 0..30 {
        let t = std::time::Instant::now();
        one.par_rows_mut().enumerate().for_each(|(i, mut r)| {
            let x = p.x[i];
            r.set(&axes, [x[0], x[1], x[2]], half(i));
        });
        t_one.push(t.elapsed().as_secs_f64());
        let t = std::time::Instant::now();
        batched.par_batches_mut().enumerate().for_each(|(c, mut rows)| {
            let i0 = c * LANES;
            rows.set(
                &axes,
                |l| {
                    let x = p.x[i0 + l];
                    [x[0], x[1], x[2]]
                },
                |l| half(i0 + l),
                |_, _| {},
            );
        });
        t_batched.push(t.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let (a, b) = (median(&mut t_one), median(&mut t_batched));
    let same = (0..n).all(|i| {
        [None, Some(0), Some(1), Some(2)].into_iter().all(|comp| {
            let (mut u, mut v) = (Vec::new(), Vec::new());
            for_each_weight(one.row(i).axes(comp), |i, j, k, w| u.push((i, j, k, w.to_bits())));
            for_each_weight(batched.row(i).axes(comp), |i, j, k, w| v.push((i, j, k, w.to_bits())));
            u == v
        })
    });
    println!(
        "row by row {:.0} ns per particle, batches of {LANES} {:.0} ns per particle, ratio {:.3} (medians of 30, {} threads, {n} particles, after {steps} steps); same bits: {same}",
        a * 1e9 / n as f64,
        b * 1e9 / n as f64,
        b / a,
        rayon::current_num_threads()
    );
    assert!(same, "the batched rows differ from the rows one at a time");
}
