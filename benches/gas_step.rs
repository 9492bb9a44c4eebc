//! One gas step on the riser grid (28 x 5 x 628) with a riser-like voidage
//! and drag field, and the pressure solve alone.

use cfddem::linsolve::{pcg, FaceLaplacian, KrylovWork, Operator, PlaneTransform, SolverParams};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let mut gas = cfddem::gas::bench_cases::riser_like(628, 1.57);
    for _ in 0..20 {
        gas.step().unwrap();
    }
    let info = gas.step().unwrap();
    eprintln!(
        "riser gas step: pressure {} iterations (rel {:.1e}), momentum {:?}, species {:?}",
        info.pressure.iterations,
        info.pressure.rel_residual,
        info.momentum.iter().map(|m| m.iterations).collect::<Vec<_>>(),
        info.species.iter().map(|m| m.iterations).collect::<Vec<_>>()
    );
    c.bench_function("gas_step_riser_28x5x628", |b| b.iter(|| gas.step().unwrap()));

    // The pressure solve alone, with the coefficients of the riser voidage and drag.
    let g = gas.grid.clone();
    let mut op = FaceLaplacian::new(&g, [false; 3]);
    let (rho, dt) = (1.2, 5e-5);
    for d in 0..3 {
        let s = g.stride(d);
        let mut bx = g.cell_box();
        bx.lo[d] = 1;
        g.for_each_in(&bx, |_, _, _, f| {
            let ef = 0.5 * (gas.eps[f - s] + gas.eps[f]);
            op.coef[d][f] = ef * ef / (rho * ef / dt + gas.drag_coef[d][f]) / (g.h[d] * g.h[d]);
        });
    }
    // Outlet: the top 28 cells of x = 0, all of y.
    for k in 600..628 {
        for j in 0..5 {
            let c = g.idx(0, j as isize, k as isize);
            let ef = gas.eps[c];
            op.bface[0][j + 5 * k] = 2.0 * ef * ef / (rho * ef / dt) / (g.h[0] * g.h[0]);
        }
    }
    op.finish(&g);
    let mut pre = PlaneTransform::new(&g, [false; 3]);
    pre.update(&g, &op);
    let mut b0 = g.field();
    g.for_each_cell(|i, j, k, c| b0[c] = ((i * 31 + j * 17 + k * 7) % 13) as f64 - 6.0);
    let mut w = KrylovWork::new(&g);
    let params = SolverParams {
        rel_tol: 1e-10,
        abs_tol: 1e-300,
        max_iter: 1000,
    };
    let mut x = g.field();
    let mut b = b0.clone();
    let info = pcg(&g, &op, &mut pre, &mut b, &mut x, &params, &mut w).unwrap();
    eprintln!(
        "riser pressure solve alone: {} iterations to {:.1e}, singular {}",
        info.iterations,
        info.rel_residual,
        op.singular()
    );
    c.bench_function("pressure_solve_riser_28x5x628", |bch| {
        bch.iter(|| {
            x.iter_mut().for_each(|v| *v = 0.0);
            b.copy_from_slice(&b0);
            pcg(&g, &op, &mut pre, &mut b, &mut x, &params, &mut w).unwrap()
        })
    });
}

criterion_group! { name = benches; config = Criterion::default().sample_size(10); targets = bench }
criterion_main!(benches);
