//! Developer tool: a bit-level fingerprint of the gas solver's state after
//! a few steps of the empty riser and of a riser-like voidage, drag and sink that change in time
//! (`cargo run --release --example gas_hash`), for checking that a change
//! of the kernels keeps every bit.
use cfddem::gas::{Gas, GasParams};
use cfddem::grid::{Boundaries, Grid, SideBc, Wall};
use std::hash::{Hash, Hasher};

fn fingerprint(gas: &Gas) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for f in gas.u.iter().chain([&gas.p]).chain(gas.species.iter().map(|s| &s.w)) {
        for v in f {
            v.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

fn main() {
    let case = cfddem::case::Case::from_file(std::path::Path::new("reference/openfoam/bench/empty_riser.toml")).unwrap();
    let mut gas = Gas::from_section(case.gas.as_ref().unwrap()).unwrap();
    for _ in 0..10 {
        gas.step().unwrap();
    }
    println!("empty_riser 10 steps: {:016x}", fingerprint(&gas));
    let mut gas = cfddem::gas::bench_cases::riser_like(200, 0.5);
    // A voidage that changes in time, so d(eps)/dt enters.
    let eps = |x: [f64; 3], s: usize| (0.9 + 0.05 * (40.0 * x[2] + 0.01 * s as f64).sin() * (90.0 * x[0]).cos()).clamp(0.6, 1.0);
    let g = gas.grid.clone();
    g.for_each_cell(|i, j, k, c| gas.eps[c] = eps(g.cell_centre(i, j, k), 0));
    for s in 0..10 {
        g.for_each_cell(|i, j, k, c| gas.eps_next[c] = eps(g.cell_centre(i, j, k), s + 1));
        gas.step().unwrap();
    }
    println!("riser-like 10 steps: {:016x}", fingerprint(&gas));
    // Budgets on (the boundary-force sums), and a box periodic in x and z
    // (the periodic copies and the plane-transform preconditioner).
    let mut gas = cfddem::gas::bench_cases::riser_like(60, 0.15);
    gas.params.budgets = true;
    let mut sum = 0.0;
    for _ in 0..5 {
        let b = gas.step().unwrap().budget.unwrap();
        sum += b.residual.abs() + b.momentum.boundary.iter().map(|v| v.abs()).sum::<f64>();
    }
    println!("riser-like with budgets 5 steps: {:016x} {:016x}", fingerprint(&gas), sum.to_bits());
    let g = Grid::new([16, 4, 12], [0.04, 0.01, 0.03], [0.0; 3]);
    let sides = [
        SideBc::Periodic,
        SideBc::Periodic,
        SideBc::Wall(Wall::NoSlip),
        SideBc::Wall(Wall::FreeSlip),
        SideBc::Periodic,
        SideBc::Periodic,
    ];
    let bc = Boundaries::new(&g, sides, vec![]).unwrap();
    let params = GasParams {
        gravity: [0.3, 0.0, -1.0],
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![("a".into(), 1e-5, 0.5)]);
    g.for_each_cell(|i, j, k, c| {
        let x = g.cell_centre(i, j, k);
        gas.u[0][c] = (300.0 * x[2]).sin();
        gas.u[2][c] = (200.0 * x[0]).cos() + 0.1 * j as f64;
        gas.species[0].w[c] = 0.5 + 0.4 * (150.0 * x[0]).sin();
        gas.eps[c] = 0.8 + 0.1 * (200.0 * x[2]).cos();
        gas.eps_next[c] = gas.eps[c];
    });
    gas.apply_velocity_bc();
    for _ in 0..5 {
        gas.step().unwrap();
    }
    println!("periodic box 5 steps: {:016x}", fingerprint(&gas));
}
