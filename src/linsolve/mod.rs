//! Matrix-free Krylov solvers on grid fields: preconditioned conjugate
//! gradients for the pressure (symmetric) and BiCGSTAB for the momentum and
//! species systems (upwind convection makes them non-symmetric).
//!
//! Every solve follows the params / info / error pattern: [`SolverParams`]
//! in, [`SolverInfo`] (iterations, relative residual) out, or a
//! [`SolverError`] that says what failed. Convergence means
//! `|b - A x|_2 <= max(rel_tol |b|_2, abs_tol)`.
//!
//! Vectors are padded grid fields ([`crate::grid::Field`]); only the entries
//! in the operator's index box are unknowns. Reductions run per z-plane in
//! parallel and are then summed in plane order, so results are bit-identical
//! for any number of threads.

use crate::grid::{Field, Grid, IndexBox};

pub mod multigrid;
pub mod plane_transform;

pub use multigrid::Multigrid;
pub use plane_transform::PlaneTransform;

/// Tolerances and limits of an iterative solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Relative residual `|r| / |b|` to reach.
    pub rel_tol: f64,
    /// Absolute residual that also counts as converged (units of `b`).
    pub abs_tol: f64,
    /// Iteration limit.
    pub max_iter: usize,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            rel_tol: 1e-10,
            abs_tol: 1e-300,
            max_iter: 500,
        }
    }
}

/// What a converged solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolverInfo {
    pub iterations: usize,
    /// `|b - A x| / |b|` at exit (0 for `b = 0`).
    pub rel_residual: f64,
    /// `|b|`.
    pub rhs_norm: f64,
}

/// Why a solve failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SolverError {
    #[error("not converged after {iterations} iterations: relative residual {rel_residual:.3e} > {rel_tol:.1e}")]
    NotConverged {
        iterations: usize,
        rel_residual: f64,
        rel_tol: f64,
    },
    #[error("breakdown ({what}) at iteration {iteration}")]
    Breakdown { iteration: usize, what: &'static str },
    #[error("non-finite residual at iteration {iteration}")]
    NonFinite { iteration: usize },
}

/// A linear operator on grid fields over an index box.
pub trait Operator: Sync {
    /// The unknowns.
    fn index_box(&self) -> IndexBox;
    /// Fill the ghost entries of `x` the operator reads (periodic copies).
    fn prepare(&self, grid: &Grid, x: &mut [f64]);
    /// `y = A x` over the box (`x` prepared).
    fn apply(&self, grid: &Grid, x: &[f64], y: &mut [f64]);
    /// True if constants are a null vector (all-Neumann pressure).
    fn singular(&self) -> bool {
        false
    }
    /// `y = A x` and `sum x y` over the box (`x` prepared); operators may
    /// fuse the two, with the sum in the order of [`dot`].
    fn apply_dot(&self, grid: &Grid, x: &[f64], y: &mut [f64]) -> f64 {
        self.apply(grid, x, y);
        dot(grid, &self.index_box(), x, y)
    }
}

/// A preconditioner `z = M^-1 r` over the operator's box.
pub trait Preconditioner {
    fn apply(&mut self, grid: &Grid, r: &[f64], z: &mut [f64]);
}

/// The pressure preconditioner (`gas.pressure_preconditioner` in case files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PressurePreconditioner {
    /// Line-smoothed semi-coarsening multigrid ([`Multigrid`]), the default.
    /// Grids with a periodic direction fall back to the plane transform.
    #[default]
    Multigrid,
    /// The cross-section transform with z-tridiagonal solves ([`PlaneTransform`]).
    PlaneTransform,
}

/// The pressure preconditioner a gas solver holds.
#[derive(Debug, Clone)]
pub enum PressurePre {
    Multigrid(Box<Multigrid>),
    PlaneTransform(Box<PlaneTransform>),
}

impl PressurePre {
    /// The preconditioner `kind` for `grid`; multigrid needs a grid without
    /// periodic directions and falls back to the plane transform otherwise.
    pub fn new(kind: PressurePreconditioner, grid: &Grid, periodic: [bool; 3]) -> PressurePre {
        match kind {
            PressurePreconditioner::Multigrid if !periodic.iter().any(|&p| p) => PressurePre::Multigrid(Box::new(Multigrid::new(grid))),
            _ => PressurePre::PlaneTransform(Box::new(PlaneTransform::new(grid, periodic))),
        }
    }

    /// Refresh from the operator's coefficients.
    pub fn update(&mut self, grid: &Grid, op: &FaceLaplacian) {
        match self {
            PressurePre::Multigrid(m) => m.update(grid, op),
            PressurePre::PlaneTransform(p) => p.update(grid, op),
        }
    }
}

impl Preconditioner for PressurePre {
    fn apply(&mut self, grid: &Grid, r: &[f64], z: &mut [f64]) {
        match self {
            PressurePre::Multigrid(m) => m.apply(grid, r, z),
            PressurePre::PlaneTransform(p) => p.apply(grid, r, z),
        }
    }
}

/// The identity.
pub struct Identity;

impl Preconditioner for Identity {
    fn apply(&mut self, grid: &Grid, r: &[f64], z: &mut [f64]) {
        let _ = grid;
        z.copy_from_slice(r);
    }
}

/// `sum_box f(idx)`: per-plane sums, by z-planes in parallel, added in
/// plane order ([`Grid::par_rows`]; deterministic for any thread count).
fn plane_sum(grid: &Grid, b: &IndexBox, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let n0 = (b.hi[0] - b.lo[0]).max(0) as usize;
    let [s] = grid.par_rows(b, PAR_MIN, [], |c0, _: &mut [&mut [f64]; 0], sums: &mut [f64; 1]| {
        for c in c0..c0 + n0 {
            sums[0] += f(c);
        }
    });
    s
}

/// Boxes smaller than this run serially (rayon's overhead would dominate);
/// the per-plane summation order is the same either way.
pub const PAR_MIN: usize = 8 * 1024;

/// `sum_box a b`.
pub fn dot(grid: &Grid, b: &IndexBox, x: &[f64], y: &[f64]) -> f64 {
    plane_sum(grid, b, |c| x[c] * y[c])
}

/// Subtract the box mean (for singular operators).
fn remove_mean(grid: &Grid, b: &IndexBox, x: &mut [f64]) {
    let mean = plane_sum(grid, b, |c| x[c]) / b.count() as f64;
    grid.for_each_in(b, |_, _, _, c| x[c] -= mean);
}

/// Work vectors of a Krylov solve, allocated once per grid.
#[derive(Debug, Clone)]
pub struct KrylovWork {
    r: Field,
    z: Field,
    p: Field,
    q: Field,
    s: Field,
    t: Field,
    r0: Field,
    v: Field,
}

impl KrylovWork {
    pub fn new(grid: &Grid) -> Self {
        let f = grid.field();
        Self {
            r: f.clone(),
            z: f.clone(),
            p: f.clone(),
            q: f.clone(),
            s: f.clone(),
            t: f.clone(),
            r0: f.clone(),
            v: f,
        }
    }
}

/// Preconditioned conjugate gradients for a symmetric positive (semi-)definite
/// operator. For a singular operator the right-hand side and the iterates are
/// kept at zero mean. `x` holds the initial guess and returns the solution.
pub fn pcg(
    grid: &Grid,
    op: &impl Operator,
    m: &mut impl Preconditioner,
    b: &mut [f64],
    x: &mut [f64],
    params: &SolverParams,
    w: &mut KrylovWork,
) -> Result<SolverInfo, SolverError> {
    let bx = op.index_box();
    let singular = op.singular();
    if singular {
        remove_mean(grid, &bx, b);
        remove_mean(grid, &bx, x);
    }
    let bnorm = dot(grid, &bx, b, b).sqrt();
    let target = (params.rel_tol * bnorm).max(params.abs_tol);
    op.prepare(grid, x);
    op.apply(grid, x, &mut w.q);
    grid.for_each_in(&bx, |_, _, _, c| w.r[c] = b[c] - w.q[c]);
    let mut rnorm = dot(grid, &bx, &w.r, &w.r).sqrt();
    let info = |it: usize, rn: f64| SolverInfo {
        iterations: it,
        rel_residual: if bnorm > 0.0 { rn / bnorm } else { 0.0 },
        rhs_norm: bnorm,
    };
    if rnorm <= target {
        return Ok(info(0, rnorm));
    }
    m.apply(grid, &w.r, &mut w.z);
    if singular {
        remove_mean(grid, &bx, &mut w.z);
    }
    grid.for_each_in(&bx, |_, _, _, c| w.p[c] = w.z[c]);
    let mut rz = dot(grid, &bx, &w.r, &w.z);
    for it in 1..=params.max_iter {
        op.prepare(grid, &mut w.p);
        let pq = op.apply_dot(grid, &w.p, &mut w.q);
        if pq <= 0.0 || !pq.is_finite() {
            return Err(SolverError::Breakdown {
                iteration: it,
                what: "p.Ap <= 0",
            });
        }
        let alpha = rz / pq;
        // x += alpha p, r -= alpha q and |r|^2 in one pass (the same
        // expressions and sum order as `axpy` and `dot`).
        let [rr] = {
            let (p, q) = (&w.p, &w.q);
            grid.par_rows(&bx, PAR_MIN, [&mut *x, &mut w.r], |c0, [x, r], [rr]| {
                let n = x.len();
                let (p, q) = (&p[c0..c0 + n], &q[c0..c0 + n]);
                for i in 0..n {
                    x[i] += alpha * p[i];
                    r[i] += -alpha * q[i];
                    *rr += r[i] * r[i];
                }
            })
        };
        rnorm = rr.sqrt();
        if !rnorm.is_finite() {
            return Err(SolverError::NonFinite { iteration: it });
        }
        if rnorm <= target {
            if singular {
                remove_mean(grid, &bx, x);
            }
            return Ok(info(it, rnorm));
        }
        m.apply(grid, &w.r, &mut w.z);
        if singular {
            remove_mean(grid, &bx, &mut w.z);
        }
        let rz_new = dot(grid, &bx, &w.r, &w.z);
        let beta = rz_new / rz;
        rz = rz_new;
        let (z, p) = (&w.z, &mut w.p);
        grid.par_update_in(&bx, PAR_MIN, p, |c, pc| z[c] + beta * pc);
    }
    Err(SolverError::NotConverged {
        iterations: params.max_iter,
        rel_residual: rnorm / bnorm,
        rel_tol: params.rel_tol,
    })
}

/// Restarts of [`bicgstab`] after a breakdown before it gives up.
const MAX_RESTARTS: usize = 5;

/// BiCGSTAB with a diagonal (Jacobi) preconditioner `1 / diag`. A
/// breakdown (`r0.r = 0` or `omega = 0`) restarts it from the current
/// iterate with the residual as the shadow vector, up to
/// `MAX_RESTARTS` times.
pub fn bicgstab(
    grid: &Grid,
    op: &Stencil7,
    b: &[f64],
    x: &mut [f64],
    params: &SolverParams,
    w: &mut KrylovWork,
) -> Result<SolverInfo, SolverError> {
    let bx = op.index_box();
    let bnorm = dot(grid, &bx, b, b).sqrt();
    let target = (params.rel_tol * bnorm).max(params.abs_tol);
    let info = |it: usize, rn: f64| SolverInfo {
        iterations: it,
        rel_residual: if bnorm > 0.0 { rn / bnorm } else { 0.0 },
        rhs_norm: bnorm,
    };
    op.prepare(grid, x);
    op.apply(grid, x, &mut w.q);
    grid.for_each_in(&bx, |_, _, _, c| {
        w.r[c] = b[c] - w.q[c];
        w.r0[c] = w.r[c];
        w.p[c] = 0.0;
        w.v[c] = 0.0;
    });
    let mut rnorm = dot(grid, &bx, &w.r, &w.r).sqrt();
    if rnorm <= target {
        return Ok(info(0, rnorm));
    }
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let mut restarts = 0;
    // The vector updates and the dot products that follow them run fused,
    // a few passes per iteration; every entry and every plane sum is the
    // same expression in the same order as the unfused loops (`dot`,
    // `axpy`), so the iterates keep their bits.
    let mut r0r = dot(grid, &bx, &w.r0, &w.r);
    let KrylovWork { r, z, p, s, t, r0, v, .. } = w;
    for it in 1..=params.max_iter {
        let mut rho_new = r0r;
        if rho_new == 0.0 || omega == 0.0 {
            // A (near-)symmetric residual can make r0.r or t.s exactly zero
            // (e.g. a square wave's two fronts): restart from the current
            // iterate with the residual as the new shadow vector, which
            // makes rho = |r|^2 > 0. Deterministic: the same arithmetic for
            // any thread count.
            if restarts == MAX_RESTARTS {
                return Err(SolverError::Breakdown {
                    iteration: it,
                    what: "rho or omega = 0 after restarts",
                });
            }
            restarts += 1;
            grid.for_each_in(&bx, |_, _, _, c| {
                r0[c] = r[c];
                p[c] = 0.0;
                v[c] = 0.0;
            });
            (rho, alpha, omega) = (1.0, 1.0, 1.0);
            rho_new = rnorm * rnorm;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        // p = r + beta (p - omega v), z = M^-1 p
        grid.par_rows(&bx, PAR_MIN, [&mut **p, &mut **z], |c0, [p, z], _: &mut [f64; 0]| {
            let n = p.len();
            let (r, v, dg) = (&r[c0..c0 + n], &v[c0..c0 + n], &op.diag[c0..c0 + n]);
            for i in 0..n {
                p[i] = r[i] + beta * (p[i] - omega * v[i]);
                z[i] = p[i] / dg[i];
            }
        });
        op.prepare(grid, z);
        let [r0v] = op.apply_dot(grid, z, v, r0);
        if r0v == 0.0 || !r0v.is_finite() {
            return Err(SolverError::Breakdown {
                iteration: it,
                what: "r0.v = 0",
            });
        }
        alpha = rho / r0v;
        // x += alpha z, s = r - alpha v, |s|^2, z = M^-1 s
        let [ss] = grid.par_rows(&bx, PAR_MIN, [&mut *x, &mut **s, &mut **z], |c0, [x, s, z], [ss]| {
            let n = x.len();
            let (r, v, dg) = (&r[c0..c0 + n], &v[c0..c0 + n], &op.diag[c0..c0 + n]);
            for i in 0..n {
                x[i] += alpha * z[i];
                s[i] = r[i] - alpha * v[i];
                *ss += s[i] * s[i];
                z[i] = s[i] / dg[i];
            }
        });
        let snorm = ss.sqrt();
        if snorm <= target {
            return Ok(info(it, snorm));
        }
        op.prepare(grid, z);
        let [tt, ts] = op.apply_dot2(grid, z, t, s);
        if tt == 0.0 {
            return Err(SolverError::Breakdown {
                iteration: it,
                what: "t = 0",
            });
        }
        omega = ts / tt;
        // x += omega z, r = s - omega t, |r|^2, r0.r
        let [rr, rr0] = grid.par_rows(&bx, PAR_MIN, [&mut *x, &mut **r], |c0, [x, r], [rr, rr0]| {
            let n = x.len();
            let (z, s, t, r0) = (&z[c0..c0 + n], &s[c0..c0 + n], &t[c0..c0 + n], &r0[c0..c0 + n]);
            for i in 0..n {
                x[i] += omega * z[i];
                r[i] = s[i] - omega * t[i];
                *rr += r[i] * r[i];
                *rr0 += r0[i] * r[i];
            }
        });
        r0r = rr0;
        rnorm = rr.sqrt();
        if !rnorm.is_finite() {
            return Err(SolverError::NonFinite { iteration: it });
        }
        if rnorm <= target {
            return Ok(info(it, rnorm));
        }
    }
    Err(SolverError::NotConverged {
        iterations: params.max_iter,
        rel_residual: rnorm / bnorm,
        rel_tol: params.rel_tol,
    })
}

/// A 7-point operator `(A x)_c = diag_c x_c - sum_d (lo_d,c x_{c-s_d} + hi_d,c x_{c+s_d})`
/// with stored coefficients (momentum and species systems).
#[derive(Debug, Clone)]
pub struct Stencil7 {
    pub unknowns: IndexBox,
    pub periodic: [bool; 3],
    pub diag: Field,
    pub lo: [Field; 3],
    pub hi: [Field; 3],
}

impl Stencil7 {
    pub fn new(grid: &Grid) -> Self {
        let f = grid.field();
        Self {
            unknowns: grid.cell_box(),
            periodic: [false; 3],
            diag: grid.field_const(1.0),
            lo: [f.clone(), f.clone(), f.clone()],
            hi: [f.clone(), f.clone(), f],
        }
    }
}

impl Operator for Stencil7 {
    fn index_box(&self) -> IndexBox {
        self.unknowns
    }
    fn prepare(&self, grid: &Grid, x: &mut [f64]) {
        grid.sync_periodic(x, self.periodic);
    }
    fn apply(&self, grid: &Grid, x: &[f64], y: &mut [f64]) {
        let [] = self.apply_rows(grid, x, y, |_, _, _: &mut [f64; 0]| {});
    }
}

impl Stencil7 {
    /// `y = A x` over the box by rows, calling `acc(c0, y_row, sums)` on
    /// each finished row (the fused dot products of [`bicgstab`]).
    #[inline]
    fn apply_rows<const M: usize>(
        &self,
        grid: &Grid,
        x: &[f64],
        y: &mut [f64],
        acc: impl Fn(usize, &[f64], &mut [f64; M]) + Sync,
    ) -> [f64; M] {
        let (sx, sy, sz) = (grid.stride(0), grid.stride(1), grid.stride(2));
        grid.par_rows(&self.unknowns, PAR_MIN, [y], |c0, [y], sums| {
            let n = y.len();
            let r = c0..c0 + n;
            let (dg, l0, h0, l1, h1, l2, h2) = (
                &self.diag[r.clone()],
                &self.lo[0][r.clone()],
                &self.hi[0][r.clone()],
                &self.lo[1][r.clone()],
                &self.hi[1][r.clone()],
                &self.lo[2][r.clone()],
                &self.hi[2][r.clone()],
            );
            let xc = &x[r.clone()];
            let (xw, xe) = (&x[c0 - sx..c0 - sx + n], &x[c0 + sx..c0 + sx + n]);
            let (xs, xn) = (&x[c0 - sy..c0 - sy + n], &x[c0 + sy..c0 + sy + n]);
            let (xb, xt) = (&x[c0 - sz..c0 - sz + n], &x[c0 + sz..c0 + sz + n]);
            for i in 0..n {
                y[i] = dg[i] * xc[i] - l0[i] * xw[i] - h0[i] * xe[i] - l1[i] * xs[i] - h1[i] * xn[i] - l2[i] * xb[i] - h2[i] * xt[i];
            }
            acc(c0, y, sums);
        })
    }

    /// `y = A x` and `sum y a` (`x` prepared).
    pub fn apply_dot(&self, grid: &Grid, x: &[f64], y: &mut [f64], a: &[f64]) -> [f64; 1] {
        self.apply_rows(grid, x, y, |c0, y, [s]| {
            for (yi, ai) in y.iter().zip(&a[c0..c0 + y.len()]) {
                *s += yi * ai;
            }
        })
    }

    /// `y = A x`, `sum y y` and `sum y a` (`x` prepared).
    pub fn apply_dot2(&self, grid: &Grid, x: &[f64], y: &mut [f64], a: &[f64]) -> [f64; 2] {
        self.apply_rows(grid, x, y, |c0, y, [yy, ya]| {
            for (yi, ai) in y.iter().zip(&a[c0..c0 + y.len()]) {
                *yy += yi * yi;
                *ya += yi * ai;
            }
        })
    }
}

/// `(A x)_c = shift_c x_c + sum_faces coef_f (x_c - x_nb)`: minus a
/// variable-coefficient Laplacian with the face coefficients already divided
/// by `h_d^2` (the pressure operator). `coef` is zero on non-periodic
/// boundary faces; a Dirichlet boundary face adds its coefficient
/// (`bface`) to `shift`.
#[derive(Debug, Clone)]
pub struct FaceLaplacian {
    pub periodic: [bool; 3],
    /// Face coefficients per direction, on face fields.
    pub coef: [Field; 3],
    /// Per side (order of [`crate::grid::Side::ALL`]), the Dirichlet
    /// coefficient of each boundary face (0 where Neumann), indexed as
    /// [`crate::grid::Boundaries::face_bc`].
    pub bface: [Vec<f64>; 6],
    /// Diagonal addition per cell (the sum of its Dirichlet faces).
    pub shift: Field,
    /// No Dirichlet face at all: constants are a null vector.
    pub is_singular: bool,
    cells: IndexBox,
}

impl FaceLaplacian {
    pub fn new(grid: &Grid, periodic: [bool; 3]) -> Self {
        let f = grid.field();
        let bface = std::array::from_fn(|s| {
            let (a, b) = crate::grid::others(s / 2);
            vec![0.0; grid.n[a] * grid.n[b]]
        });
        Self {
            periodic,
            coef: [f.clone(), f.clone(), f.clone()],
            bface,
            shift: f,
            is_singular: true,
            cells: grid.cell_box(),
        }
    }

    /// Recompute `shift` and `is_singular` from `bface`.
    pub fn finish(&mut self, grid: &Grid) {
        self.shift.iter_mut().for_each(|v| *v = 0.0);
        let mut any = false;
        for s in crate::grid::Side::ALL {
            let d = s.dir();
            let (a, b) = crate::grid::others(d);
            for q in 0..grid.n[b] {
                for r in 0..grid.n[a] {
                    let v = self.bface[s.index()][r + grid.n[a] * q];
                    if v != 0.0 {
                        any = true;
                        let mut c = [0isize; 3];
                        c[a] = r as isize;
                        c[b] = q as isize;
                        c[d] = if s.is_hi() { grid.n[d] as isize - 1 } else { 0 };
                        self.shift[grid.idx(c[0], c[1], c[2])] += v;
                    }
                }
            }
        }
        self.is_singular = !any;
    }
}

impl Operator for FaceLaplacian {
    fn index_box(&self) -> IndexBox {
        self.cells
    }
    fn prepare(&self, grid: &Grid, x: &mut [f64]) {
        grid.sync_periodic(x, self.periodic);
    }
    fn apply(&self, grid: &Grid, x: &[f64], y: &mut [f64]) {
        let [] = self.apply_rows(grid, x, y, None);
    }
    fn apply_dot(&self, grid: &Grid, x: &[f64], y: &mut [f64]) -> f64 {
        let [s] = self.apply_rows(grid, x, y, Some(x));
        s
    }
    fn singular(&self) -> bool {
        self.is_singular
    }
}

impl FaceLaplacian {
    /// `y = A x` over the cells by rows, and `sum y a` when `a` is given
    /// (`x` prepared).
    #[inline]
    fn apply_rows<const M: usize>(&self, grid: &Grid, x: &[f64], y: &mut [f64], a: Option<&[f64]>) -> [f64; M] {
        let (sx, sy, sz) = (grid.stride(0), grid.stride(1), grid.stride(2));
        let [cx, cy, cz] = &self.coef;
        grid.par_rows(&self.cells, PAR_MIN, [y], |c0, [y], sums| {
            let n = y.len();
            let r = c0..c0 + n;
            let (sh, xc) = (&self.shift[r.clone()], &x[r.clone()]);
            let (cw, ce) = (&cx[r.clone()], &cx[c0 + sx..c0 + sx + n]);
            let (cs, cn) = (&cy[r.clone()], &cy[c0 + sy..c0 + sy + n]);
            let (cb, ct) = (&cz[r.clone()], &cz[c0 + sz..c0 + sz + n]);
            let (xw, xe) = (&x[c0 - sx..c0 - sx + n], &x[c0 + sx..c0 + sx + n]);
            let (xs, xn) = (&x[c0 - sy..c0 - sy + n], &x[c0 + sy..c0 + sy + n]);
            let (xb, xt) = (&x[c0 - sz..c0 - sz + n], &x[c0 + sz..c0 + sz + n]);
            for i in 0..n {
                let v = xc[i];
                y[i] = sh[i] * v
                    + cw[i] * (v - xw[i])
                    + ce[i] * (v - xe[i])
                    + cs[i] * (v - xs[i])
                    + cn[i] * (v - xn[i])
                    + cb[i] * (v - xb[i])
                    + ct[i] * (v - xt[i]);
            }
            if let Some(a) = a {
                for (yi, ai) in y.iter().zip(&a[r]) {
                    sums[0] += yi * ai;
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Poisson problem with a known solution: PCG with the plane-transform
    /// preconditioner converges in one or two iterations on uniform
    /// coefficients, BiCGSTAB solves the same system.
    #[test]
    fn poisson_uniform_coefficients() {
        let g = Grid::new([12, 5, 40], [0.03, 0.0125, 0.1], [0.0; 3]);
        let mut op = FaceLaplacian::new(&g, [false; 3]);
        for d in 0..3 {
            let inv = 1.0 / (g.h[d] * g.h[d]);
            let mut bx = g.cell_box();
            bx.lo[d] = 1;
            g.for_each_in(&bx, |_, _, _, f| op.coef[d][f] = inv);
        }
        // Dirichlet on the whole top.
        let top = 5;
        for v in op.bface[top].iter_mut() {
            *v = 2.0 / (g.h[2] * g.h[2]);
        }
        op.finish(&g);
        let mut exact = g.field();
        g.for_each_cell(|i, j, k, c| exact[c] = ((i * 7 + j * 3 + k) % 11) as f64);
        let mut b = g.field();
        op.apply(&g, &exact, &mut b);
        let mut x = g.field();
        let mut w = KrylovWork::new(&g);
        let mut pre = PlaneTransform::new(&g, [false; 3]);
        pre.update(&g, &op);
        let params = SolverParams {
            rel_tol: 1e-12,
            ..Default::default()
        };
        let info = pcg(&g, &op, &mut pre, &mut b.clone(), &mut x, &params, &mut w).unwrap();
        assert!(info.iterations <= 3, "{info:?}");
        let mut err: f64 = 0.0;
        g.for_each_cell(|_, _, _, c| err = err.max((x[c] - exact[c]).abs()));
        assert!(err < 1e-8, "{err}");
        let mut st = Stencil7::new(&g);
        g.for_each_cell(|_, _, _, c| {
            st.diag[c] = op.shift[c];
            for d in 0..3 {
                let s = g.stride(d);
                st.lo[d][c] = op.coef[d][c];
                st.hi[d][c] = op.coef[d][c + s];
                st.diag[c] += op.coef[d][c] + op.coef[d][c + s];
            }
        });
        let mut x2 = g.field();
        let info2 = bicgstab(&g, &st, &b, &mut x2, &params, &mut w).unwrap();
        assert!(info2.iterations < 200);
        let mut err2: f64 = 0.0;
        g.for_each_cell(|_, _, _, c| err2 = err2.max((x2[c] - exact[c]).abs()));
        assert!(err2 < 1e-7, "{err2}");
    }

    /// Implicit upwind advection of a square wave on a periodic line, started
    /// from the old field: the first residual lives on the two fronts only
    /// and its symmetry makes a plain BiCGSTAB break down (omega or rho
    /// exactly 0); the solver restarts with a new shadow residual instead.
    #[test]
    fn bicgstab_survives_the_square_wave_breakdown() {
        let n = 64;
        let g = Grid::new([n, 1, 1], [1.0, 1.0 / n as f64, 1.0 / n as f64], [0.0; 3]);
        for cfl in [0.5, 1.0, 2.0] {
            let mut st = Stencil7::new(&g);
            st.periodic = [true, false, false];
            let mut b = g.field();
            g.for_each_cell(|i, _, _, c| {
                st.diag[c] = 1.0 + cfl;
                st.lo[0][c] = cfl;
                b[c] = if i < n as isize / 2 { 1.0 } else { 0.0 };
            });
            let mut x = b.clone();
            let params = SolverParams {
                rel_tol: 1e-12,
                ..Default::default()
            };
            let mut w = KrylovWork::new(&g);
            let info = bicgstab(&g, &st, &b, &mut x, &params, &mut w).unwrap_or_else(|e| panic!("cfl {cfl}: {e:?}"));
            // The residual of the answer, independently.
            let mut worst: f64 = 0.0;
            g.for_each_cell(|i, _, _, c| {
                let up = if i == 0 { g.idx(n as isize - 1, 0, 0) } else { c - 1 };
                worst = worst.max(((1.0 + cfl) * x[c] - cfl * x[up] - b[c]).abs());
            });
            assert!(worst < 1e-9, "cfl {cfl}: residual {worst} after {info:?}");
        }
    }
}
