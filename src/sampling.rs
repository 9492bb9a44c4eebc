//! Sampling during a run, for the riser analyses (ANALYSES.md sections 1–6).
//!
//! A [`Sampler`] is built when the case has an `[analysis]` section and a
//! gas. After every gas step it records the time series a user needs to see
//! that the run is statistically steady (solids holdup, particles held, the
//! cumulative solids fed and removed, the pressure drop, the outlet
//! composition); from `analysis.start` on it accumulates cell time averages
//! (every `sample_every` gas steps) and, every `snapshot_every` gas steps, the
//! instantaneous analyses: clusters on the x–z projection, and the particle
//! Reynolds numbers and mass-transfer coefficients (pdfs, dense/dilute means,
//! the particle-averaged `k_mt` map). Everything else is computed at the end
//! by the pure functions of [`crate::analysis`] ([`crate::riser`] writes it).
//!
//! Choices (documented here because the spec leaves them open):
//! - cell-centred gas velocity is the mean of the cell's two faces;
//! - the solids velocity of a cell is the volume-weighted mean of the
//!   velocities of the mobile particles whose centre lies in the cell;
//! - frozen particles (a fixed bend) count in `phi` (they occupy volume and
//!   the gas sees them) but not in the holdup series, which is the mobile
//!   solids over the whole domain;
//! - clusters are sought in the rows below the bottom of the outlet (the
//!   fixed bend above it is not a cluster);
//! - a particle is "dense" when `1 - eps` interpolated at its centre exceeds
//!   `dense_phi`;
//! - uncertainties of per-particle means are taken over snapshots (the mean
//!   of each snapshot is one sample), since particles of one snapshot are
//!   correlated.

use crate::analysis::clusters::{self, Cluster, ClusterParams, Nearness};
use crate::analysis::particles::CellMeanMap;
use crate::analysis::stats::Histogram;
use crate::case::{AnalysisSection, Case};
use crate::coupling::Coupling;
use crate::dem::Dem;
use crate::gas::Gas;
use crate::grid::{cell_of, PatchKind};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// One row of the riser time series (every gas step).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct RiserRow {
    /// s
    pub time: f64,
    /// Volume of the mobile particles over the domain volume.
    pub holdup: f64,
    /// Mobile particles held.
    pub particles: usize,
    /// Solids fed so far, kg.
    pub solids_in: f64,
    /// Solids removed by the outlets so far, kg.
    pub solids_out: f64,
    /// Row-mean pressure of the bottom row minus that of the top fit row, Pa.
    pub dp: f64,
    /// Flux-weighted reactant mass fraction at the outflow (NaN without).
    pub w_out: f64,
    /// Flux-weighted tracer mass fraction at the outflow (NaN without).
    pub tracer_out: f64,
    /// Largest CFL number of the step.
    pub cfl: f64,
}

/// The sums of the cell time averages (interior cells, `i + nx (j + ny k)`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Averages {
    pub samples: u64,
    pub phi: Vec<f64>,
    pub w: Vec<f64>,
    /// Cell-centred gas velocity, m/s.
    pub ug: [Vec<f64>; 3],
    /// Solids volume times velocity per cell, m^4/s, and solids volume, m^3.
    pub vs: [Vec<f64>; 3],
    pub vol_s: Vec<f64>,
    /// `eps u_z w` and `eps u_z` per cell (the cup average).
    pub cup_num: Vec<f64>,
    pub cup_den: Vec<f64>,
}

/// Per-particle statistics over the snapshots.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ParticleSamples {
    pub re_all: Histogram,
    pub re_dense: Histogram,
    pub re_dilute: Histogram,
    pub kmt_all: Histogram,
    pub kmt_dense: Histogram,
    pub kmt_dilute: Histogram,
    /// Per snapshot: mean `k_mt` (m/s) of all, dense and dilute particles
    /// (NaN where there were none).
    pub kmt_means: Vec<[f64; 3]>,
    /// Per snapshot: mean `Re_p` of all, dense and dilute particles.
    pub re_means: Vec<[f64; 3]>,
    /// Time-averaged particle-mean `k_mt` per x–z column, m/s.
    pub kmt_map: CellMeanMap,
}

/// The sampler of a run.
#[derive(Debug, Clone)]
pub struct Sampler {
    pub spec: AnalysisSection,
    pub reactant: Option<usize>,
    pub tracer: Option<usize>,
    /// Superficial inflow velocity, m/s.
    pub u: f64,
    /// Rate constant of the reactant, 1/s.
    pub k_r: f64,
    /// Particle diameter of the feed (or the mean initial one), m.
    pub d_p: f64,
    /// Height of the bottom of the outflow patches (the domain top if none), m.
    pub z_outlet: f64,
    /// Highest row centre of the K_ov fit, m.
    pub fit_end: f64,
    /// Cells `[nx, ny, nz]` and sizes, m.
    pub n: [usize; 3],
    pub h: [f64; 3],
    pub origin: [f64; 3],
    pub series: Vec<RiserRow>,
    pub avg: Averages,
    pub clusters: Vec<Cluster>,
    /// Per snapshot: how near it came to a cluster (reported with the
    /// clusters, and what a run without any shows).
    pub nearness: Vec<Nearness>,
    pub snapshots: u64,
    pub particles: ParticleSamples,
    /// The tracer pulse on the inflow (start, width), s, if the case has one.
    pub pulse: Option<(f64, f64)>,
    /// Gas steps seen.
    pub(crate) steps: u64,
    fit_end_row: usize,
}

impl Sampler {
    /// A sampler for the case, or `None` without `[analysis]` or gas.
    pub fn new(case: &Case, gas: &Gas, dem: Option<&Dem>) -> Option<Sampler> {
        let spec = case.analysis.clone()?;
        let gs = case.gas.as_ref()?;
        let species_index = |name: &str| gs.species.iter().position(|s| s.name == name);
        let k_r_of = |s: usize| -> f64 {
            case.coupling
                .as_ref()
                .and_then(|c| c.reactions.iter().find(|r| r.species == gs.species[s].name).map(|r| r.k_r))
                .unwrap_or(0.0)
        };
        let reactant = match &spec.reactant {
            Some(n) => species_index(n),
            None => (0..gs.species.len()).find(|&s| k_r_of(s) > 0.0),
        };
        let tracer = spec.tracer.as_deref().and_then(species_index);
        let k_r = reactant.map(k_r_of).unwrap_or(0.0);
        // Superficial velocity of the inflow patches (area-weighted).
        let g = &gas.grid;
        let (mut q, mut a) = (0.0, 0.0);
        let mut z_outlet = g.origin[2] + g.extent()[2];
        for p in &gas.bc.patches {
            let area = (p.hi[0] - p.lo[0]) * (p.hi[1] - p.lo[1]);
            match &p.kind {
                PatchKind::Inflow { velocity, .. } => {
                    q += velocity * area;
                    a += area;
                }
                PatchKind::Outflow { .. } => {
                    // The patch's lowest height: its z range on a side wall, the top otherwise.
                    let zlo = if p.side.dir() == 2 { g.origin[2] + g.extent()[2] } else { p.lo[1] };
                    z_outlet = z_outlet.min(zlo);
                }
            }
        }
        let u = if a > 0.0 { q / a } else { 0.0 };
        let d_p = dem
            .and_then(|d| d.inserter.as_ref().map(|i| i.spec.diameter))
            .or_else(|| {
                dem.filter(|d| !d.particles.is_empty())
                    .map(|d| 2.0 * d.particles.radius.iter().sum::<f64>() / d.particles.len() as f64)
            })
            .unwrap_or(0.0);
        let fit_end = spec.fit_end.unwrap_or(z_outlet - 2.0 * g.h[2]);
        let fit_end_row = (((fit_end - g.origin[2]) / g.h[2] - 0.5).round().max(0.0) as usize).min(g.n[2] - 1);
        let pulse = tracer.and_then(|t| gas.pulses.iter().find(|p| p.species == t).map(|p| (p.start, p.width)));
        let nc = g.n[0] * g.n[1] * g.n[2];
        let z = || vec![0.0; nc];
        let hist_re = || Histogram::new_log(0.1, 1e4, 100);
        let hist_k = || Histogram::new(0.0, 1.0, 100);
        Some(Sampler {
            reactant,
            tracer,
            u,
            k_r,
            d_p,
            z_outlet,
            fit_end,
            n: g.n,
            h: g.h,
            origin: g.origin,
            series: Vec::new(),
            avg: Averages {
                samples: 0,
                phi: z(),
                w: z(),
                ug: [z(), z(), z()],
                vs: [z(), z(), z()],
                vol_s: z(),
                cup_num: z(),
                cup_den: z(),
            },
            clusters: Vec::new(),
            nearness: Vec::new(),
            snapshots: 0,
            particles: ParticleSamples {
                re_all: hist_re(),
                re_dense: hist_re(),
                re_dilute: hist_re(),
                kmt_all: hist_k(),
                kmt_dense: hist_k(),
                kmt_dilute: hist_k(),
                kmt_means: Vec::new(),
                re_means: Vec::new(),
                kmt_map: CellMeanMap::new(g.n[0], g.n[2]),
            },
            pulse,
            steps: 0,
            fit_end_row,
            spec,
        })
    }

    /// Interior index of a cell.
    #[inline]
    fn cell(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    /// The interior cell holding `x` (clamped to the grid).
    fn cell_of(&self, x: &[f64; 3]) -> [usize; 3] {
        cell_of(self.origin, self.h, self.n, x)
    }

    /// Record a finished gas step (call before particles are inserted or
    /// removed, so the coupling's per-particle diagnostics match the store).
    pub fn after_gas_step(&mut self, gas: &Gas, dem: Option<&Dem>, coupling: Option<&Coupling>, cfl: f64) {
        self.steps += 1;
        let g = &gas.grid;
        let time = gas.time;
        // Time series.
        let (held_vol, held_n, fed, out) = match dem {
            Some(d) => {
                let p = &d.particles;
                let (mut v, mut n) = (0.0, 0usize);
                for i in 0..p.len() {
                    if !p.is_frozen(i) {
                        v += 4.0 / 3.0 * PI * p.radius[i].powi(3);
                        n += 1;
                    }
                }
                let fed = d.inserter.as_ref().map(|i| i.inserted_mass).unwrap_or(0.0);
                (v, n, fed, d.outlets.removed_mass.iter().sum::<f64>())
            }
            None => (0.0, 0, 0.0, 0.0),
        };
        let ext = g.extent();
        let row_mean_p = |k: usize| -> f64 {
            let mut s = 0.0;
            for j in 0..g.n[1] {
                for i in 0..g.n[0] {
                    s += gas.p[g.idx(i as isize, j as isize, k as isize)];
                }
            }
            s / (g.n[0] * g.n[1]) as f64
        };
        let (_, cup) = gas.outflow();
        self.series.push(RiserRow {
            time,
            holdup: held_vol / (ext[0] * ext[1] * ext[2]),
            particles: held_n,
            solids_in: fed,
            solids_out: out,
            dp: row_mean_p(0) - row_mean_p(self.fit_end_row),
            w_out: self.reactant.map(|s| cup[s]).unwrap_or(f64::NAN),
            tracer_out: self.tracer.map(|s| cup[s]).unwrap_or(f64::NAN),
            cfl,
        });
        if time < self.spec.start * (1.0 - 1e-12) {
            return;
        }
        if self.steps.is_multiple_of(self.spec.sample_every) {
            self.sample_averages(gas, dem);
        }
        if self.steps.is_multiple_of(self.spec.snapshot_every) {
            self.snapshot(gas, dem, coupling);
        }
    }

    fn sample_averages(&mut self, gas: &Gas, dem: Option<&Dem>) {
        let g = &gas.grid;
        let a = &mut self.avg;
        a.samples += 1;
        let w = self.reactant.map(|s| &gas.species[s].w);
        let mut c = 0usize;
        g.for_each_cell(|_, _, _, idx| {
            let eps = gas.eps[idx];
            a.phi[c] += 1.0 - eps;
            let u: [f64; 3] = std::array::from_fn(|d| 0.5 * (gas.u[d][idx] + gas.u[d][idx + g.stride(d)]));
            for (sum, v) in a.ug.iter_mut().zip(u) {
                sum[c] += v;
            }
            if let Some(w) = w {
                a.w[c] += w[idx];
                a.cup_num[c] += eps * u[2] * w[idx];
            }
            a.cup_den[c] += eps * u[2];
            c += 1;
        });
        let mut avg = std::mem::take(&mut self.avg);
        self.for_each_mobile(dem, |c, vol, v| {
            avg.vol_s[c] += vol;
            for (sum, vd) in avg.vs.iter_mut().zip(v) {
                sum[c] += vol * vd;
            }
        });
        self.avg = avg;
    }

    /// `f(cell, volume m^3, velocity m/s)` for every mobile particle, by the
    /// cell holding its centre.
    fn for_each_mobile(&self, dem: Option<&Dem>, mut f: impl FnMut(usize, f64, [f64; 3])) {
        let Some(d) = dem else { return };
        let p = &d.particles;
        for i in 0..p.len() {
            if p.is_frozen(i) {
                continue;
            }
            let x = p.x[i];
            let [ci, cj, ck] = self.cell_of(&[x[0], x[1], x[2]]);
            let v = p.v[i];
            f(self.cell(ci, cj, ck), 4.0 / 3.0 * PI * p.radius[i].powi(3), [v[0], v[1], v[2]]);
        }
    }

    fn snapshot(&mut self, gas: &Gas, dem: Option<&Dem>, coupling: Option<&Coupling>) {
        self.snapshots += 1;
        let g = &gas.grid;
        let [nx, ny, nz] = self.n;
        let nc = nx * ny * nz;
        // Projected fields for the clusters.
        let mut phi3 = vec![0.0; nc];
        let mut w3 = vec![0.0; nc];
        let mut c = 0usize;
        let w = self.reactant.map(|s| &gas.species[s].w);
        g.for_each_cell(|_, _, _, idx| {
            phi3[c] = 1.0 - gas.eps[idx];
            w3[c] = w.map(|w| w[idx]).unwrap_or(0.0);
            c += 1;
        });
        let mut vz3 = vec![f64::NAN; nc];
        let (mut sv, mut sw) = (vec![0.0; nc], vec![0.0; nc]);
        self.for_each_mobile(dem, |c, vol, v| {
            sv[c] += vol * v[2];
            sw[c] += vol;
        });
        for c in 0..nc {
            if sw[c] > 0.0 {
                vz3[c] = sv[c] / sw[c];
            }
        }
        // Clusters are sought below the outlet: the bend's fixed packing
        // above it is not a cluster.
        let nzc = ((((self.z_outlet - self.origin[2]) / self.h[2]).floor().max(1.0)) as usize).min(nz);
        let m = nx * ny * nzc;
        let mut proj = clusters::project(nx, ny, nzc, self.h[0], self.h[2], &phi3[..m], &w3[..m], Some(&vz3[..m]));
        proj.origin = [self.origin[0], self.origin[2]];
        let cs = &self.spec.clusters;
        let params = ClusterParams {
            phi_edge: cs.phi_edge,
            phi_core: cs.phi_core,
            min_area: cs.min_area,
        };
        self.clusters.extend(clusters::detect(&proj, &params, gas.time));
        self.nearness.push(clusters::nearness(&proj, &params, gas.time));
        // Particle statistics from the coupling's diagnostics of this step.
        let (Some(d), Some(cp), Some(s)) = (dem, coupling, self.reactant) else {
            return;
        };
        let diag = &cp.diag;
        let p = &d.particles;
        let slots = diag.slots(&p.id);
        let dense_phi = self.spec.dense_phi;
        let (origin, h, cells) = (self.origin, self.h, self.n);
        let ps = &mut self.particles;
        let mut sums = [[0.0f64; 2]; 3]; // [all, dense, dilute] x [k_mt, n]
        let mut sums_re = [0.0f64; 3];
        for (i, slot) in slots.iter().enumerate() {
            let Some(n) = *slot else { continue };
            if p.is_frozen(i) {
                continue;
            }
            let re = diag.re[n];
            let k = diag.k_mt[s][n];
            let dense = 1.0 - diag.eps[n] > dense_phi;
            ps.re_all.add(re);
            ps.kmt_all.add(k);
            if dense {
                ps.re_dense.add(re);
                ps.kmt_dense.add(k);
            } else {
                ps.re_dilute.add(re);
                ps.kmt_dilute.add(k);
            }
            let b = if dense { 1 } else { 2 };
            for q in [0, b] {
                sums[q][0] += k;
                sums[q][1] += 1.0;
                sums_re[q] += re;
            }
            let x = p.x[i];
            let [ci, _, ck] = cell_of(origin, h, cells, &[x[0], x[1], x[2]]);
            ps.kmt_map.add(ci, ck, k);
        }
        let mean = |a: f64, n: f64| if n > 0.0 { a / n } else { f64::NAN };
        ps.kmt_means.push(std::array::from_fn(|q| mean(sums[q][0], sums[q][1])));
        ps.re_means.push(std::array::from_fn(|q| mean(sums_re[q], sums[q][1])));
    }

    /// Area of the cross-section (x–y), m^2.
    pub fn cross_section(&self) -> f64 {
        self.h[0] * self.n[0] as f64 * self.h[1] * self.n[1] as f64
    }
}
