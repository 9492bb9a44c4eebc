//! Per-kernel timings of the riser gas step (developer tool):
//! `cargo run --release --example gas_kernels`.
use cfddem::grid::Grid;
use cfddem::linsolve::{dot, FaceLaplacian, Multigrid, Operator, PlaneTransform, Preconditioner};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(n: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..n)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn main() {
    let g = Grid::new([28, 5, 628], [0.07, 0.006, 1.57], [0.0; 3]);
    let mut op = FaceLaplacian::new(&g, [false; 3]);
    for d in 0..3 {
        let mut bx = g.cell_box();
        bx.lo[d] = 1;
        g.for_each_in(&bx, |_, _, _, f| op.coef[d][f] = 1.0 / (g.h[d] * g.h[d]));
    }
    for k in 600..628 {
        for j in 0..5 {
            op.bface[0][j + 5 * k] = 2.0 / (g.h[0] * g.h[0]);
        }
    }
    op.finish(&g);
    let mut pre = PlaneTransform::new(&g, [false; 3]);
    pre.update(&g, &op);
    let x = g.field_const(1.0);
    let mut y = g.field();
    let bx = g.cell_box();
    let ta = time(50, || op.apply(&g, &x, &mut y));
    let tp = time(50, || pre.apply(&g, &x, &mut y));
    let td = time(50, || {
        std::hint::black_box(dot(&g, &bx, &x, &x));
    });
    let tu = time(50, || pre.update(&g, &op));
    let mut mg = Multigrid::new(&g);
    let tmu = time(20, || mg.update(&g, &op));
    let tm = time(50, || mg.apply(&g, &x, &mut y));
    println!(
        "multigrid ({} levels): V-cycle {:.3} ms, update {:.3} ms",
        mg.depth(),
        tm * 1e3,
        tmu * 1e3
    );
    println!(
        "cells {}: laplacian apply {:.3} ms, plane-transform apply {:.3} ms, update {:.3} ms, dot {:.3} ms",
        bx.count(),
        ta * 1e3,
        tp * 1e3,
        tu * 1e3,
        td * 1e3
    );
    let mut gas = cfddem::case::Case::from_file(std::path::Path::new("reference/openfoam/bench/empty_riser.toml"))
        .map(|c| cfddem::gas::Gas::from_section(c.gas.as_ref().unwrap()).unwrap())
        .unwrap();
    for _ in 0..3 {
        gas.step().unwrap();
    }
    gas.timers = Default::default();
    let ts = time(5, || {
        gas.step().unwrap();
    });
    println!("gas step {:.1} ms; sub-stages over 5 steps: {:?}", ts * 1e3, gas.timers.seconds());
}
