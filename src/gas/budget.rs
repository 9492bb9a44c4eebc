//! Gas and species mass budgets of one step:
//! `residual = m^{n+1} - m^n - (in - out - consumed + clipped)`, kg.
//!
//! The gas budget closes to the pressure solver's tolerance (the residual is
//! the sum of the continuity residuals), the species budgets to the species
//! solver's tolerance; both to round-off when the solvers are converged
//! tightly. `relative` divides by the largest of the masses and throughputs.

use super::Gas;
use crate::grid::FaceBc;

/// One species' budget over a step, kg.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeciesBudget {
    pub name: String,
    pub mass_before: f64,
    pub mass_after: f64,
    pub inflow: f64,
    pub outflow: f64,
    /// Removed by the sink.
    pub consumed: f64,
    /// Added by clipping to [0, 1].
    pub clipped: f64,
    pub residual: f64,
    pub relative: f64,
}

/// The gas mass budget over a step, kg, with the species'.
#[derive(Debug, Clone, PartialEq)]
pub struct GasBudget {
    pub mass_before: f64,
    pub mass_after: f64,
    pub inflow: f64,
    pub outflow: f64,
    pub residual: f64,
    pub relative: f64,
    pub species: Vec<SpeciesBudget>,
}

/// Gas and species masses at the current level (`eps`), kg.
pub(super) fn masses(gas: &Gas) -> (f64, Vec<f64>) {
    let g = &gas.grid;
    let rv = gas.params.rho * g.cell_volume();
    let m = rv * g.sum_cells(&gas.eps);
    let ms = gas
        .species
        .iter()
        .map(|s| {
            let mut t = 0.0;
            g.for_each_cell(|_, _, _, c| t += gas.eps[c] * s.w[c]);
            rv * t
        })
        .collect();
    (m, ms)
}

/// Close the budgets after the species solve (before `eps <- eps_next`).
pub(super) fn close(gas: &Gas, before: &(f64, Vec<f64>)) -> GasBudget {
    let g = &gas.grid;
    let rho = gas.params.rho;
    let dt = gas.params.dt;
    let rv = rho * g.cell_volume();
    let mass_after = rv * g.sum_cells(&gas.eps_next);
    let (mut inflow, mut outflow) = (0.0, 0.0);
    gas.bc.for_each_boundary_face(g, |side, face, _c, fbc| {
        let d = side.dir();
        let q = -side.outward() * rho * gas.flux[d][face] * g.face_area(d) * dt;
        match fbc {
            FaceBc::Inflow(_) => inflow += q,
            FaceBc::Outflow(_) => outflow -= q,
            _ => {}
        }
    });
    let residual = mass_after - before.0 - (inflow - outflow);
    let scale = mass_after.max(before.0).max(inflow.abs()).max(outflow.abs()).max(1e-300);
    let species = gas
        .species
        .iter()
        .zip(&before.1)
        .map(|(s, &mb)| {
            let mut t = 0.0;
            g.for_each_cell(|_, _, _, c| t += gas.eps_next[c] * s.w[c]);
            let ma = rv * t;
            let f = s.last_fluxes;
            let residual = ma - mb - (f.inflow - f.outflow - f.consumed + f.clipped);
            let scale = ma
                .max(mb)
                .max(f.inflow.abs())
                .max(f.outflow.abs())
                .max(f.consumed.abs())
                .max(1e-300);
            SpeciesBudget {
                name: s.name.clone(),
                mass_before: mb,
                mass_after: ma,
                inflow: f.inflow,
                outflow: f.outflow,
                consumed: f.consumed,
                clipped: f.clipped,
                residual,
                relative: residual.abs() / scale,
            }
        })
        .collect();
    GasBudget {
        mass_before: before.0,
        mass_after,
        inflow,
        outflow,
        residual,
        relative: residual.abs() / scale,
        species,
    }
}
