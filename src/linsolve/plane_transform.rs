//! A fast-transform preconditioner for tall, thin grids (the riser: 28 x 5 x 628).
//!
//! The pressure operator `-div(c grad p)` is approximated by one whose face
//! coefficients are constant within each z-plane (the plane means of the
//! true ones): then the x- and y-parts are diagonalised by the eigenvectors
//! of the small 1D Laplacians across the cross-section (dense `nx x nx` and
//! `ny x ny` transforms, computed once), and each of the `nx ny` modes leaves
//! a tridiagonal system along z, solved exactly. The approximation is exact
//! for coefficients that vary only along z (axial voidage profiles), so PCG
//! needs few iterations for riser voidage; lateral variation costs more.
//! Outflow faces on part of a side (the riser outlet) enter as a per-plane
//! diagonal shift (their coefficient spread over the plane); an outflow over
//! a whole side enters the 1D matrices as a Dirichlet end. A periodic z
//! direction is transformed as well, with the global mean coefficients.
//!
//! Why not ICCG or algebraic multigrid: the 628-long axis makes the smallest
//! eigenvalues tiny, ICCG needs ~180 iterations, and point-coarsening
//! multigrid stops at the 5-cell width; the transform handles the long axis
//! directly and its cost per cell is ~`2 (nx + ny)` multiply-adds.

use super::{FaceLaplacian, Preconditioner};
use crate::grid::{others, Grid, Side, NG};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// The plane-transform preconditioner; see the module docs.
#[derive(Debug, Clone)]
pub struct PlaneTransform {
    n: [usize; 3],
    periodic: [bool; 3],
    /// Whole-side Dirichlet flags, per side.
    full: [bool; 6],
    /// Eigenvectors, row-major `q[d][i * n + a]` (component `i` of vector `a`).
    q: [Vec<f64>; 3],
    /// Eigenvalues of the unit 1D matrices.
    lam: [Vec<f64>; 3],
    /// The x eigenvectors transposed: `qxt[a * nx + i]`.
    qxt: Vec<f64>,
    /// Per-plane coefficient means (x, y), per z-face (z), per-plane shift.
    ax: Vec<f64>,
    ay: Vec<f64>,
    az: Vec<f64>,
    sigma: Vec<f64>,
    /// Factored tridiagonals per (plane, mode): `1/denominator`, `c'`.
    inv: Vec<f64>,
    cp: Vec<f64>,
    /// Modal scale for a periodic z: `1 / eigenvalue` per (c, mode).
    modal: Vec<f64>,
    /// Index of the null mode of a singular operator.
    zero_mode: Option<usize>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    initialised: bool,
}

impl PlaneTransform {
    pub fn new(grid: &Grid, periodic: [bool; 3]) -> Self {
        let n = grid.n;
        let nm = n[0] * n[1];
        Self {
            n,
            periodic,
            full: [false; 6],
            q: Default::default(),
            lam: Default::default(),
            qxt: Vec::new(),
            ax: vec![0.0; n[2]],
            ay: vec![0.0; n[2]],
            az: vec![0.0; n[2] + 1],
            sigma: vec![0.0; n[2]],
            inv: vec![0.0; nm * n[2]],
            cp: vec![0.0; nm * n[2]],
            modal: vec![0.0; nm * n[2]],
            zero_mode: None,
            t1: vec![0.0; nm * n[2]],
            t2: vec![0.0; nm * n[2]],
            initialised: false,
        }
    }

    /// Eigen-decompose the unit 1D matrix of direction `d`.
    fn eigen_1d(&mut self, d: usize) {
        let n = self.n[d];
        let mut t = DMatrix::<f64>::zeros(n, n);
        let mut face = |a: usize, b: usize| {
            t[(a, a)] += 1.0;
            t[(b, b)] += 1.0;
            t[(a, b)] -= 1.0;
            t[(b, a)] -= 1.0;
        };
        for i in 0..n.saturating_sub(1) {
            face(i, i + 1);
        }
        if self.periodic[d] {
            face(n - 1, 0);
        } else if d < 2 {
            if self.full[2 * d] {
                t[(0, 0)] += 2.0;
            }
            if self.full[2 * d + 1] {
                t[(n - 1, n - 1)] += 2.0;
            }
        }
        let e = t.symmetric_eigen();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
        self.lam[d] = order.iter().map(|&a| e.eigenvalues[a].max(0.0)).collect();
        let mut q = vec![0.0; n * n];
        for (col, &a) in order.iter().enumerate() {
            for i in 0..n {
                q[i * n + col] = e.eigenvectors[(i, a)];
            }
        }
        if d == 0 {
            self.qxt = (0..n * n).map(|ai| q[(ai % n) * n + ai / n]).collect();
        }
        self.q[d] = q;
    }

    /// Refresh the plane means and factorisations from the operator.
    pub fn update(&mut self, grid: &Grid, op: &FaceLaplacian) {
        let n = self.n;
        let nm = n[0] * n[1];
        let mut full = [false; 6];
        for s in Side::ALL {
            full[s.index()] = !self.periodic[s.dir()] && op.bface[s.index()].iter().all(|&v| v > 0.0);
        }
        if !self.initialised || full != self.full {
            self.full = full;
            for d in 0..3 {
                if d < 2 || self.periodic[2] {
                    self.eigen_1d(d);
                }
            }
            self.initialised = true;
        }
        // Plane means.
        for k in 0..n[2] {
            let kk = k as isize;
            let mut sx = 0.0;
            let mut cnt = 0usize;
            let i0 = if self.periodic[0] { 0 } else { 1 };
            for j in 0..n[1] as isize {
                for i in i0..n[0] as isize {
                    sx += op.coef[0][grid.idx(i, j, kk)];
                    cnt += 1;
                }
            }
            self.ax[k] = if cnt > 0 { sx / cnt as f64 } else { 0.0 };
            let mut sy = 0.0;
            let mut cnt = 0usize;
            let j0 = if self.periodic[1] { 0 } else { 1 };
            for j in j0..n[1] as isize {
                for i in 0..n[0] as isize {
                    sy += op.coef[1][grid.idx(i, j, kk)];
                    cnt += 1;
                }
            }
            self.ay[k] = if cnt > 0 { sy / cnt as f64 } else { 0.0 };
            self.sigma[k] = 0.0;
        }
        for k in 0..=n[2] {
            let mut s = 0.0;
            for j in 0..n[1] as isize {
                for i in 0..n[0] as isize {
                    s += op.coef[2][grid.idx(i, j, k as isize)];
                }
            }
            self.az[k] = s / nm as f64;
        }
        if !self.periodic[2] {
            self.az[0] = 0.0;
            self.az[n[2]] = 0.0;
        }
        // Dirichlet faces: whole z-sides as tridiagonal ends, the rest as shifts.
        for s in Side::ALL {
            if self.periodic[s.dir()] {
                continue;
            }
            let d = s.dir();
            let (a, b) = others(d);
            let vals = &op.bface[s.index()];
            if full[s.index()] && d == 2 {
                let mean = vals.iter().sum::<f64>() / vals.len() as f64;
                self.az[if s.is_hi() { n[2] } else { 0 }] = mean;
                continue;
            }
            if full[s.index()] {
                continue; // in the 1D matrix, scaled by the plane mean
            }
            for q in 0..n[b] {
                for r in 0..n[a] {
                    let v = vals[r + n[a] * q];
                    if v != 0.0 {
                        let k = match d {
                            2 => {
                                if s.is_hi() {
                                    n[2] - 1
                                } else {
                                    0
                                }
                            }
                            _ => q,
                        };
                        self.sigma[k] += v / nm as f64;
                    }
                }
            }
        }
        self.zero_mode = if op.is_singular { Some(0) } else { None };
        if self.periodic[2] {
            let nz = n[2] as f64;
            let ax = self.ax.iter().sum::<f64>() / nz;
            let ay = self.ay.iter().sum::<f64>() / nz;
            let az = self.az[..n[2]].iter().sum::<f64>() / nz;
            let sg = self.sigma.iter().sum::<f64>() / nz;
            for c in 0..n[2] {
                for b in 0..n[1] {
                    for a in 0..n[0] {
                        let mu = ax * self.lam[0][a] + ay * self.lam[1][b] + az * self.lam[2][c] + sg;
                        let m = a + n[0] * b;
                        let zero = op.is_singular && a == 0 && b == 0 && c == 0;
                        self.modal[c * nm + m] = if zero || mu <= 0.0 { 0.0 } else { 1.0 / mu };
                    }
                }
            }
            return;
        }
        // Thomas factorisation per mode along z.
        for k in 0..n[2] {
            for b in 0..n[1] {
                for a in 0..n[0] {
                    let m = a + n[0] * b;
                    let mu = self.ax[k] * self.lam[0][a] + self.ay[k] * self.lam[1][b] + self.sigma[k];
                    let diag = mu + self.az[k] + self.az[k + 1];
                    let lower = if k > 0 { -self.az[k] } else { 0.0 };
                    let upper = if k + 1 < n[2] { -self.az[k + 1] } else { 0.0 };
                    let pinned = self.zero_mode == Some(m) && k == 0;
                    let (diag, upper) = if pinned { (1.0, 0.0) } else { (diag, upper) };
                    let lower = if self.zero_mode == Some(m) && k == 1 { 0.0 } else { lower };
                    let prev = if k > 0 { self.cp[(k - 1) * nm + m] } else { 0.0 };
                    let den = diag - lower * prev;
                    let den = if den.abs() > 0.0 { den } else { 1.0 };
                    self.inv[k * nm + m] = 1.0 / den;
                    self.cp[k * nm + m] = upper / den;
                }
            }
        }
    }
}

impl Preconditioner for PlaneTransform {
    fn apply(&mut self, grid: &Grid, r: &[f64], z: &mut [f64]) {
        let [nx, ny, nz] = self.n;
        let nm = nx * ny;
        let (qx, qy) = (&self.q[0], &self.q[1]);
        // A: forward transforms per plane into t1 (mode-major within a plane).
        self.t1
            .par_chunks_mut(nm)
            .zip(self.t2.par_chunks_mut(nm))
            .enumerate()
            .for_each(|(k, (out, tmp))| {
                tmp.iter_mut().for_each(|v| *v = 0.0);
                for j in 0..ny {
                    let row = grid.idx(0, j as isize, k as isize);
                    let t = &mut tmp[j * nx..(j + 1) * nx];
                    for i in 0..nx {
                        let ri = r[row + i];
                        let qrow = &qx[i * nx..(i + 1) * nx];
                        for a in 0..nx {
                            t[a] += qrow[a] * ri;
                        }
                    }
                }
                out.iter_mut().for_each(|v| *v = 0.0);
                for j in 0..ny {
                    for b in 0..ny {
                        let w = qy[j * ny + b];
                        let (o, t) = (&mut out[b * nx..(b + 1) * nx], &tmp[j * nx..(j + 1) * nx]);
                        for a in 0..nx {
                            o[a] += w * t[a];
                        }
                    }
                }
            });
        // B: along z.
        if self.periodic[2] {
            let qz = &self.q[2];
            let t1 = &self.t1;
            self.t2.par_chunks_mut(nm).enumerate().for_each(|(c, o)| {
                o.iter_mut().for_each(|v| *v = 0.0);
                for k in 0..nz {
                    let w = qz[k * nz + c];
                    for m in 0..nm {
                        o[m] += w * t1[k * nm + m];
                    }
                }
            });
            for (v, s) in self.t2.iter_mut().zip(&self.modal) {
                *v *= s;
            }
            let t2 = &self.t2;
            self.t1.par_chunks_mut(nm).enumerate().for_each(|(k, o)| {
                o.iter_mut().for_each(|v| *v = 0.0);
                for c in 0..nz {
                    let w = qz[k * nz + c];
                    for m in 0..nm {
                        o[m] += w * t2[c * nm + m];
                    }
                }
            });
        } else {
            let t = &mut self.t1;
            let zero = self.zero_mode;
            if let Some(m) = zero {
                t[m] = 0.0;
            }
            for (v, inv) in t[..nm].iter_mut().zip(&self.inv[..nm]) {
                *v *= inv;
            }
            for k in 1..nz {
                let lower = -self.az[k];
                let (prev, cur) = t.split_at_mut(k * nm);
                let prev = &prev[(k - 1) * nm..];
                let inv = &self.inv[k * nm..(k + 1) * nm];
                for m in 0..nm {
                    cur[m] = (cur[m] - lower * prev[m]) * inv[m];
                }
            }
            for k in (0..nz - 1).rev() {
                let (cur, next) = t.split_at_mut((k + 1) * nm);
                let cur = &mut cur[k * nm..];
                let cp = &self.cp[k * nm..(k + 1) * nm];
                for m in 0..nm {
                    cur[m] -= cp[m] * next[m];
                }
            }
        }
        // C: inverse transforms per plane (axpy form: contiguous inner loops).
        let plane = grid.stride(2);
        let t1 = &self.t1;
        let qxt = &self.qxt;
        z.par_chunks_mut(plane)
            .skip(NG)
            .zip(self.t2.par_chunks_mut(nm))
            .enumerate()
            .for_each(|(k, (zp, tmp))| {
                let base = (k + NG) * plane;
                let tk = &t1[k * nm..(k + 1) * nm];
                let tmp = &mut tmp[..nx];
                for j in 0..ny {
                    // tmp[a] = sum_b qy[j, b] t[b, a]
                    tmp.iter_mut().for_each(|v| *v = 0.0);
                    for b in 0..ny {
                        let w = qy[j * ny + b];
                        for (t, v) in tmp.iter_mut().zip(&tk[b * nx..(b + 1) * nx]) {
                            *t += w * v;
                        }
                    }
                    // out[i] = sum_a qx[i, a] tmp[a]
                    let row = grid.idx(0, j as isize, k as isize) - base;
                    let out = &mut zp[row..row + nx];
                    out.iter_mut().for_each(|v| *v = 0.0);
                    for (a, &w) in tmp.iter().enumerate() {
                        for (o, q) in out.iter_mut().zip(&qxt[a * nx..(a + 1) * nx]) {
                            *o += q * w;
                        }
                    }
                }
            });
    }
}
