//! The closures pass as it was before `closures::math` (ef5cbe1): one
//! particle at a time, Beetstra (2007) and Gunn (1978) through libm's `ln`,
//! `exp` and `pow`. Built only with the `closures_ab` feature, for
//! `examples/closures_ab.rs`, which alternates it with the batched pass in
//! one process (the host's drift makes separate runs useless for a
//! difference of a few per cent of the coupling). [`LIBM`] selects it; a
//! case with other laws than Beetstra and Gunn gets these two anyway.

use super::{Coupling, SinkSpec};
use crate::closures::drag::{DragInput, DragLaw};
use crate::closures::mass_transfer::{MassTransferInput, MassTransferLaw};
use crate::dem::Dem;
use crate::gas::Gas;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::sync::atomic::AtomicBool;

/// Whether the closures pass is this libm one.
pub static LIBM: AtomicBool = AtomicBool::new(false);

/// Beetstra et al. (2007) through libm (the formula of `drag::beetstra2007`).
#[derive(Debug, Clone, Copy)]
struct LibmBeetstra;

impl DragLaw for LibmBeetstra {
    fn f(&self, i: DragInput) -> f64 {
        let eps = i.eps;
        let phi = (1.0 - eps).max(0.0);
        let e2 = eps * eps;
        let f0 = 10.0 * phi / e2 + e2 * (1.0 + 1.5 * phi.sqrt());
        if i.re <= 0.0 {
            return f0;
        }
        let ln_re = i.re.ln();
        let num = 0.413 * i.re / (24.0 * e2) * (1.0 / eps + 3.0 * phi * eps + 8.4 * (-0.343 * ln_re).exp());
        let den = 1.0 + (3.0 * phi * std::f64::consts::LN_10 - 0.5 * (1.0 + 4.0 * phi) * ln_re).exp();
        f0 + num / den
    }
}

/// Gunn (1978) through libm (the formula of `mass_transfer::gunn1978`).
#[derive(Debug, Clone, Copy)]
struct LibmGunn;

impl MassTransferLaw for LibmGunn {
    fn sh(&self, i: MassTransferInput) -> f64 {
        let e = i.eps;
        let re = i.re.max(0.0);
        let re02 = re.powf(0.2);
        let re07 = re02 * re.sqrt();
        (7.0 - 10.0 * e + 5.0 * e * e) * (1.0 + 0.7 * re02 * i.sc_cbrt) + (1.33 - 2.4 * e + 1.2 * e * e) * re07 * i.sc_cbrt
    }
}

/// `SinkSpec::sink` of one particle.
#[inline(always)]
fn sink_one<M: MassTransferLaw>(sp: &SinkSpec, law: &M, rho: f64, d: f64, active: bool, eps: f64, re: f64) -> (f64, f64, f64) {
    let v = law.sh(MassTransferInput {
        eps,
        re,
        sc_cbrt: sp.sc_cbrt,
    });
    let k = v * sp.d_ab / d;
    let kr = if active { sp.k_r } else { 0.0 };
    let av = 6.0 / d;
    let k_eff = if kr > 0.0 { kr * k / (av * k + kr) } else { 0.0 };
    (rho * PI * d * d * k_eff, v, k)
}

impl Coupling {
    pub(super) fn closures_libm(&mut self, gas: &Gas, dem: &Dem) {
        let (law, mt) = (LibmBeetstra, LibmGunn);
        let g = &gas.grid;
        let (rho, mu) = (gas.params.rho, gas.params.mu);
        let p = &dem.particles;
        let samples = &dem.fluid_samples;
        // Where a particle has no sample (inserted since the last gas step,
        // or the first step), the same fields at its present position.
        let eps_f = &gas.eps;
        let ws = &self.weights;
        let drag_one = |i: usize| {
            let (eps, ug) = match samples.get(i) {
                Some(s) if s.is_set() => (s.eps, s.u),
                _ => {
                    let w = &ws.row(i);
                    (
                        Self::interp(g, w, None, eps_f),
                        Self::gas_u_at(self.params.linear_to_wall, gas, w, p.x[i]),
                    )
                }
            };
            let v = p.v[i];
            let d = 2.0 * p.radius[i];
            let r = eps * rho * (ug - v).norm() * d / mu;
            let f = law.f(DragInput { eps, re: r });
            (3.0 * PI * mu * d * eps * f, v, eps, r, f)
        };
        let sink = |s: usize| SinkSpec {
            d_ab: gas.species[s].d_ab,
            k_r: self.params.k_r[s],
            sc_cbrt: (mu / (rho * gas.species[s].d_ab)).cbrt(),
        };
        let first = (!gas.species.is_empty()).then(|| sink(0));
        let dg = &mut self.diag;
        let drag_out = self
            .k_drag
            .par_iter_mut()
            .zip(self.v_dep.par_iter_mut())
            .zip(dg.eps.par_iter_mut().zip(dg.re.par_iter_mut()))
            .zip(dg.f.par_iter_mut().zip(dg.id.par_iter_mut()));
        match (first, self.alpha.first_mut(), dg.sh.first_mut(), dg.k_mt.first_mut()) {
            (Some(sp), Some(al), Some(sh), Some(km)) => drag_out
                .zip(al.par_iter_mut().zip(sh.par_iter_mut().zip(km.par_iter_mut())))
                .enumerate()
                .for_each(|(i, ((((k, vd), (ep, re)), (fo, id)), (al, (sh, km))))| {
                    (*k, *vd, *ep, *re, *fo) = drag_one(i);
                    *id = p.id[i];
                    (*al, *sh, *km) = sink_one(&sp, &mt, rho, 2.0 * p.radius[i], p.active[i], *ep, *re);
                }),
            _ => drag_out.enumerate().for_each(|(i, (((k, vd), (ep, re)), (fo, id)))| {
                (*k, *vd, *ep, *re, *fo) = drag_one(i);
                *id = p.id[i];
            }),
        }
        for s in 1..gas.species.len() {
            let sp = sink(s);
            let (eps, re) = (&self.diag.eps, &self.diag.re);
            self.alpha[s]
                .par_iter_mut()
                .zip(self.diag.sh[s].par_iter_mut().zip(self.diag.k_mt[s].par_iter_mut()))
                .enumerate()
                .for_each(|(i, (al, (sh, km)))| {
                    (*al, *sh, *km) = sink_one(&sp, &mt, rho, 2.0 * p.radius[i], p.active[i], eps[i], re[i]);
                });
        }
    }
}
