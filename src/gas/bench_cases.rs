//! Gas set-ups shared by the benches and the developer examples (not part
//! of the solver): the riser grid's cross-section with a riser-like voidage,
//! drag and species sink.

use super::{Gas, GasParams, Scheme};
use crate::grid::{Boundaries, Grid, Patch, PatchKind, Side, SideBc, Wall};

/// Riser-like voidage: dense bottom, denser near the walls, a few clusters.
pub fn riser_eps(x: [f64; 3]) -> f64 {
    let wall = (-(x[0].min(0.07 - x[0])) / 0.005).exp();
    let bottom = (-x[2] / 0.3).exp();
    let cluster = 0.5 + 0.5 * (40.0 * x[2]).sin() * (90.0 * x[0]).cos();
    (0.985 - 0.08 * bottom - 0.05 * wall - 0.03 * cluster * bottom).clamp(0.6, 1.0)
}

/// `28 x 5 x nz` cells over `0.07 x 0.0125 x lz` m, inflow 5 m/s at the
/// bottom with two species, the outlet on the top 0.07 m of the left wall,
/// Barton, gravity, the voidage of [`riser_eps`] with the drag and the
/// reactant's sink that go with it. `riser_like(628, 1.57)` is the
/// `gas_step` bench's case.
pub fn riser_like(nz: usize, lz: f64) -> Gas {
    let g = Grid::new([28, 5, nz], [0.07, 0.0125, lz], [0.0; 3]);
    let patches = vec![
        Patch {
            name: "inlet".into(),
            side: Side::ZLo,
            lo: [0.0, 0.0],
            hi: [0.07, 0.0125],
            kind: PatchKind::Inflow {
                velocity: 5.0,
                species: vec![0.01, 1.0],
                superficial: false,
            },
        },
        Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, lz - 0.07],
            hi: [0.0125, lz],
            kind: PatchKind::Outflow { pressure: 0.0 },
        },
    ];
    let bc = Boundaries::new(&g, [SideBc::Wall(Wall::NoSlip); 6], patches).unwrap();
    let params = GasParams {
        rho: 1.2,
        mu: 1.8e-5,
        dt: 5e-5,
        gravity: [0.0, 0.0, -9.81],
        scheme: Scheme::Barton,
        ..Default::default()
    };
    let mut gas = Gas::new(
        g.clone(),
        bc,
        params,
        vec![("reactant".into(), 2e-5, 0.0), ("tracer".into(), 2e-5, 0.0)],
    );
    g.for_each_cell(|i, j, k, c| {
        let e = riser_eps(g.cell_centre(i, j, k));
        gas.eps[c] = e;
        gas.eps_next[c] = e;
        gas.species[0].sink_coef[c] = 100.0 * (1.0 - e);
        for d in 0..3 {
            gas.drag_coef[d][c] = 3e5 * (1.0 - e);
        }
    });
    gas
}
