//! Gas and species mass budgets of one step:
//! `residual = m^{n+1} - m^n - (in - out - consumed + clipped)`, kg;
//! and the gas momentum budget on the staggered control volumes,
//! `residual = M^{n+1} - M^n - (boundary + pressure + gravity + exchange)`,
//! N s (see [`MomentumBudget`]).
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

/// The gas momentum budget over a step per component, N s (kg m/s).
///
/// `M = sum_faces V rho eps_f u_f` over the unknown faces of each component
/// (the gas on the staggered control volumes, `eps_f` the mean of the two
/// cells). Summed over all volumes, backward Euler, the predictor and the
/// projection give exactly
/// `M^{n+1} - M^n = boundary + pressure_walls + pressure_solids + gravity + exchange`:
/// every interior flux cancels between neighbouring volumes, and the
/// projection's `-eps_f grad p'` and `K` parts join the predictor's into
/// the `p^{n+1}` and `u^{n+1}` terms. The residual is the momentum solver's
/// and the pressure solver's tolerance (round-off when both are tight).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MomentumBudget {
    /// `M^n`, N s.
    pub before: [f64; 3],
    /// `M^{n+1}`, N s.
    pub after: [f64; 3],
    /// `dt` times the force through the domain boundary by convection,
    /// viscous stress and the deferred correction: wall shear, inflow and
    /// outflow momentum fluxes, N s.
    pub boundary: [f64; 3],
    /// `-dt sum V grad p^{n+1}`: telescopes to the pressure of the end cells
    /// on the boundary, N s.
    pub pressure_walls: [f64; 3],
    /// `dt sum V (1 - eps_f) grad p^{n+1}`: the counterpart of the pressure
    /// force on the particles (zero without them), N s.
    pub pressure_solids: [f64; 3],
    /// `dt sum V rho eps_f^{n+1} g`, N s.
    pub gravity: [f64; 3],
    /// `dt sum V (f - K u^{n+1})`: the interphase exchange, N s.
    pub exchange: [f64; 3],
    pub residual: [f64; 3],
    /// Largest `|residual|` over the components relative to the largest
    /// term of any component.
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
    pub momentum: MomentumBudget,
}

/// The gas momentum on each component's unknown faces, with the voidage
/// `eps` and velocity `u` given, N s.
fn momentum(gas: &Gas, eps: &[f64]) -> [f64; 3] {
    let g = &gas.grid;
    let rv = gas.params.rho * g.cell_volume();
    std::array::from_fn(|d| {
        let s = g.stride(d);
        let mut t = 0.0;
        g.for_each_in(&super::unknown_box(g, gas.bc.periodic, d), |_, _, _, f| {
            t += rv * 0.5 * (eps[f - s] + eps[f]) * gas.u[d][f];
        });
        t
    })
}

/// What the budgets need from the start of a step: the gas mass, the
/// species masses (kg) and the momentum (N s).
pub(super) struct Before {
    mass: f64,
    species: Vec<f64>,
    momentum: [f64; 3],
}

/// Gas and species masses and the momentum at the current level (`eps`).
pub(super) fn before(gas: &Gas) -> Before {
    let (mass, species) = masses(gas);
    Before {
        mass,
        species,
        momentum: momentum(gas, &gas.eps),
    }
}

/// Gas and species masses at the current level (`eps`), kg.
fn masses(gas: &Gas) -> (f64, Vec<f64>) {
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
pub(super) fn close(gas: &Gas, before: &Before) -> GasBudget {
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
    let residual = mass_after - before.mass - (inflow - outflow);
    let scale = mass_after.max(before.mass).max(inflow.abs()).max(outflow.abs()).max(1e-300);
    let species = gas
        .species
        .iter()
        .zip(&before.species)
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
        momentum: momentum_budget(gas, before.momentum),
        mass_before: before.mass,
        mass_after,
        inflow,
        outflow,
        residual,
        relative: residual.abs() / scale,
        species,
    }
}

/// The momentum budget (after the projection, before `eps <- eps_next`).
fn momentum_budget(gas: &Gas, before: [f64; 3]) -> MomentumBudget {
    let g = &gas.grid;
    let (rho, dt) = (gas.params.rho, gas.params.dt);
    let vol = g.cell_volume();
    let en = &gas.eps_next;
    let mut b = MomentumBudget {
        before,
        after: momentum(gas, en),
        ..Default::default()
    };
    for d in 0..3 {
        let s = g.stride(d);
        b.boundary[d] = dt * gas.boundary_force[d];
        let (mut pw, mut ps, mut gr, mut ex) = (0.0, 0.0, 0.0, 0.0);
        g.for_each_in(&super::unknown_box(g, gas.bc.periodic, d), |_, _, _, f| {
            let ef = 0.5 * (en[f - s] + en[f]);
            let grad = (gas.p[f] - gas.p[f - s]) / g.h[d];
            pw -= vol * dt * grad;
            ps += vol * dt * (1.0 - ef) * grad;
            gr += vol * dt * rho * ef * gas.params.gravity[d];
            ex += vol * dt * (gas.force[d][f] - gas.drag_coef[d][f] * gas.u[d][f]);
        });
        (b.pressure_walls[d], b.pressure_solids[d], b.gravity[d], b.exchange[d]) = (pw, ps, gr, ex);
        b.residual[d] = b.after[d] - b.before[d] - (b.boundary[d] + pw + ps + gr + ex);
    }
    // One scale for all components: the largest term of any (a component
    // whose terms all cancel, as across a symmetric channel, has round-off
    // of the others' size).
    let scale = (0..3)
        .flat_map(|d| {
            [
                b.before[d],
                b.after[d],
                b.boundary[d],
                b.pressure_walls[d],
                b.pressure_solids[d],
                b.gravity[d],
                b.exchange[d],
            ]
        })
        .fold(1e-300f64, |m, v| m.max(v.abs()));
    b.relative = b.residual.iter().fold(0.0f64, |m, r| m.max(r.abs() / scale));
    b
}
