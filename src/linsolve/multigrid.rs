//! A geometric multigrid V-cycle as the preconditioner of the pressure CG.
//!
//! ## Why this design
//! The riser grid (28 x 5 x 628 cells of 2.5 x 1.2 x 2.5 mm) is tall, thin
//! and anisotropic: the coupling across the 5-cell depth (y) is four times
//! the coupling in x and z. Point smoothers cannot damp the errors that are
//! smooth in x and z but rough in y, so the smoother here solves exactly
//! along *lines* in the direction of strongest coupling (the smallest cell
//! size: y on the riser), and the grid is coarsened only in the two other
//! directions (semi-coarsening). Lines of one colour in a red-black pattern
//! do not touch each other, so a sweep is a fixed sequence of tridiagonal
//! solves: deterministic for any thread count.
//!
//! - **Levels:** cells are paired along each coarsened direction (an odd
//!   count leaves the last cell single) until those directions have one
//!   cell; 28 x 5 x 628 gives 11 levels down to 1 x 5 x 1.
//! - **Coarse operators:** the face coefficients of a coarse face are the sum
//!   of the fine face coefficients on it, halved when the grid was coarsened
//!   along the face normal (twice the distance between centres). This is the
//!   rediscretised operator for uniform coefficients, and it keeps the
//!   pressure level set by a Dirichlet (outlet) face: boundary faces are
//!   coarsened the same way. Plain Galerkin with piecewise-constant
//!   transfers would double the coefficients per level and stall.
//! - **Transfers:** restriction sums the fine residuals of a coarse cell
//!   (the transpose of piecewise-constant prolongation), so the cycle is
//!   symmetric: pre-smoothing red then black, post-smoothing black then red,
//!   the coarsest level solved by symmetric sweeps (exactly when it is a
//!   single line).
//! - **Singular operators** (all-Neumann, no outlet): the last pivot of a
//!   line that has no other coupling is regularised (a fixed symmetric
//!   change), and PCG removes the mean.
//!
//! Cost per V-cycle: about five fine-grid matrix-vector products.

use super::{FaceLaplacian, Preconditioner};
use crate::grid::{Grid, Side, SyncPtr};
use rayon::prelude::*;

/// `flags!(f(args), [c1, c2, ...])` calls `f::<c1, c2, ...>(args)` with
/// each const-generic flag set from the run-time condition in its place
/// (a row kernel specialised for its neighbour tests): one nested `if` per
/// flag, each condition evaluated once.
macro_rules! flags {
    ($f:ident($($arg:expr),*), [$($c:expr),+]) => {
        flags!(@go $f($($arg),*), [], [$($c),+])
    };
    (@go $f:ident($($arg:expr),*), [$($set:tt),*], []) => {
        $f::<$($set),*>($($arg),*)
    };
    (@go $f:ident($($arg:expr),*), [$($set:tt),*], [$c:expr $(, $rest:expr)*]) => {
        if $c {
            flags!(@go $f($($arg),*), [$($set,)* true], [$($rest),*])
        } else {
            flags!(@go $f($($arg),*), [$($set,)* false], [$($rest),*])
        }
    };
}

/// Levels with fewer cells than this are smoothed and their residuals
/// formed serially (rayon's overhead would dominate); the arithmetic is the
/// same either way.
const PAR_LEVEL: usize = 4096;

/// One level: cells `n`, compact indexing `i + n0 (j + n1 k)`.
#[derive(Debug, Clone)]
struct Level {
    n: [usize; 3],
    stride: [usize; 3],
    /// Coefficient of the low / high face of each cell per direction (the
    /// Dirichlet coefficient on a boundary face, 0 on a Neumann one).
    clo: [Vec<f64>; 3],
    chi: [Vec<f64>; 3],
    /// Thomas factors along the line direction: `1 / pivot` and `c'`.
    inv: Vec<f64>,
    /// The diagonal as [`residual_row`] sums it (`cl0 + ch0 + cl1 + ch1 +
    /// cl2 + ch2`, in that order), formed once per update.
    rdiag: Vec<f64>,
    cp: Vec<f64>,
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    /// Line right-hand side scratch.
    d: Vec<f64>,
    /// Forward-elimination scratch of [`Level::sweep_y`].
    t: Vec<f64>,
}

impl Level {
    fn new(n: [usize; 3]) -> Level {
        let len = n[0] * n[1] * n[2];
        let z = vec![0.0; len];
        Level {
            n,
            stride: [1, n[0], n[0] * n[1]],
            clo: [z.clone(), z.clone(), z.clone()],
            chi: [z.clone(), z.clone(), z.clone()],
            inv: z.clone(),
            rdiag: z.clone(),
            cp: z.clone(),
            x: z.clone(),
            b: z.clone(),
            r: z.clone(),
            t: z,
            d: vec![0.0; n[0].max(n[1]).max(n[2])],
        }
    }

    fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn diag(&self, c: usize) -> f64 {
        (0..3).map(|d| self.clo[d][c] + self.chi[d][c]).sum()
    }

    /// Factor the tridiagonal matrices along `line`, and form the
    /// residual's diagonal.
    fn factor(&mut self, line: usize) {
        let [c0, c1, c2] = &self.clo;
        let [h0, h1, h2] = &self.chi;
        for (c, v) in self.rdiag.iter_mut().enumerate() {
            *v = c0[c] + h0[c] + c1[c] + h1[c] + c2[c] + h2[c];
        }
        let sl = self.stride[line];
        let nl = self.n[line];
        let (a, b) = crate::grid::others(line);
        // Every line on its own (the order of the lines does not matter).
        let starts = (0..self.n[b]).flat_map(|q| (0..self.n[a]).map(move |p| (p, q)));
        for c0 in starts.map(|(p, q)| p * self.stride[a] + q * self.stride[b]) {
            let mut prev = 0.0;
            for j in 0..nl {
                let c = c0 + j * sl;
                let diag = self.diag(c);
                let lower = if j > 0 { -self.clo[line][c] } else { 0.0 };
                let upper = if j + 1 < nl { -self.chi[line][c] } else { 0.0 };
                let mut den = diag - lower * prev;
                if den <= 1e-12 * diag || den <= 0.0 {
                    // A line with no other coupling (singular operator): pin it.
                    den = if diag > 0.0 { diag } else { 1.0 };
                }
                self.inv[c] = 1.0 / den;
                self.cp[c] = upper / den;
                prev = self.cp[c];
            }
        }
    }

    /// Lines along y (the riser's case): all lines of one colour in a
    /// z-plane are eliminated together, row by row, so the inner loops run
    /// along x in memory order. The same arithmetic as [`Level::sweep_general`].
    fn sweep_y(&mut self, colour: usize) {
        let [n0, n1, n2] = self.n;
        let [_, s1, s2] = self.stride;
        let (xw, tw) = (SyncPtr(self.x.as_mut_ptr()), SyncPtr(self.t.as_mut_ptr()));
        let (b, inv, cp) = (&self.b, &self.inv, &self.cp);
        let [cl0, cl1, cl2] = &self.clo;
        let [ch0, _, ch2] = &self.chi;
        let len = self.len();
        // Plane k writes x and t only at its own cells of colour
        // (colour + k) % 2 in i; it reads x at the other colour in its own
        // plane and at i of the same parity in planes k -/+ 1, whose lines
        // have the other colour: no cell is written by one plane and read
        // or written by another within a sweep, so the planes may run at
        // the same time, each with the arithmetic of the serial sweep.
        let plane = |k: usize| {
            let i0 = (colour + k) % 2;
            let base = k * s2;
            let a = SweepArgs {
                x: xw,
                t: tw,
                b,
                inv,
                cp,
                cl: [cl0, cl1, cl2],
                ch: [ch0, ch2],
                n0,
                s1,
                s2,
            };
            for j in 0..n1 {
                let row = base + j * s1;
                flags!(sweep_fwd_row(&a, row, i0), [j > 0, k > 0, k + 1 < n2]);
            }
            for j in (0..n1).rev() {
                let row = base + j * s1;
                flags!(sweep_back_row(&a, row, i0), [j + 1 < n1]);
            }
        };
        assert!([self.x.len(), self.t.len(), self.b.len(), self.inv.len(), self.cp.len()]
            .iter()
            .all(|&l| l == len));
        if len < PAR_LEVEL {
            (0..n2).for_each(plane);
        } else {
            (0..n2).into_par_iter().for_each(plane);
        }
    }

    /// Solve every line of colour `colour`.
    fn sweep(&mut self, line: usize, colour: usize) {
        if line == 1 {
            self.sweep_y(colour)
        } else {
            self.sweep_general(line, colour)
        }
    }

    /// Solve every line of colour `colour` ((sum of the two other
    /// coordinates) mod 2) with the current neighbour values.
    #[allow(clippy::needless_range_loop)] // j indexes the line and the scratch together
    fn sweep_general(&mut self, line: usize, colour: usize) {
        let (a, b) = crate::grid::others(line);
        let (sa, sb, sl) = (self.stride[a], self.stride[b], self.stride[line]);
        let (na, nb, nl) = (self.n[a], self.n[b], self.n[line]);
        let x = &mut self.x;
        let d = &mut self.d;
        for q in 0..nb {
            for p in 0..na {
                if (p + q) % 2 != colour {
                    continue;
                }
                let c0 = p * sa + q * sb;
                for j in 0..nl {
                    let c = c0 + j * sl;
                    let mut s = self.b[c];
                    if p > 0 {
                        s += self.clo[a][c] * x[c - sa];
                    }
                    if p + 1 < na {
                        s += self.chi[a][c] * x[c + sa];
                    }
                    if q > 0 {
                        s += self.clo[b][c] * x[c - sb];
                    }
                    if q + 1 < nb {
                        s += self.chi[b][c] * x[c + sb];
                    }
                    d[j] = s;
                }
                // Thomas: forward with the stored factors, then back.
                let mut prev = 0.0;
                for j in 0..nl {
                    let c = c0 + j * sl;
                    let lower = if j > 0 { -self.clo[line][c] } else { 0.0 };
                    prev = (d[j] - lower * prev) * self.inv[c];
                    d[j] = prev;
                }
                let mut next = 0.0;
                for j in (0..nl).rev() {
                    let c = c0 + j * sl;
                    next = d[j] - self.cp[c] * next;
                    x[c] = next;
                }
            }
        }
    }

    /// `r = b - A x`, by z-planes (in parallel on the large levels). A
    /// neighbour term is left out where the cell has no neighbour (its
    /// coefficient may still be a Dirichlet face's, which counts in the
    /// diagonal only); [`residual_row`] takes the tests on j and k as
    /// constants and peels the ends of the row, each cell the same
    /// expression in the same order.
    fn residual(&mut self) {
        let [n0, n1, n2] = self.n;
        let [_, s1, s2] = self.stride;
        let (x, b) = (&self.x[..], &self.b[..]);
        let cl = [&self.clo[0][..], &self.clo[1][..], &self.clo[2][..]];
        let ch = [&self.chi[0][..], &self.chi[1][..], &self.chi[2][..]];
        let rdiag = &self.rdiag[..];
        let plane = |(k, rp): (usize, &mut [f64])| {
            for j in 0..n1 {
                let row = j * s1 + k * s2;
                let out = &mut rp[j * s1..j * s1 + n0];
                let a = RowArgs {
                    x,
                    b,
                    cl,
                    ch,
                    dg: rdiag,
                    row,
                    n0,
                    s1,
                    s2,
                };
                flags!(residual_row(&a, out), [j > 0, j + 1 < n1, k > 0, k + 1 < n2]);
            }
        };
        if self.len() < PAR_LEVEL {
            self.r.chunks_mut(s2).enumerate().for_each(plane);
        } else {
            self.r.par_chunks_mut(s2).enumerate().for_each(plane);
        }
    }

    /// Visit every cell with its coordinates and the index of its coarse
    /// cell on the level of `cn` cells (coarsened along `coarsen`).
    #[inline]
    fn for_each_with_coarse(&self, coarsen: [bool; 3], cn: [usize; 3], mut f: impl FnMut(usize, [usize; 3], usize)) {
        let [n0, n1, n2] = self.n;
        let m = |d: usize, i: usize| if coarsen[d] { i / 2 } else { i };
        for k in 0..n2 {
            for j in 0..n1 {
                let row = n0 * (j + n1 * k);
                let crow = cn[0] * (m(1, j) + cn[1] * m(2, k));
                for i in 0..n0 {
                    f(row + i, [i, j, k], crow + m(0, i));
                }
            }
        }
    }
}

/// The multigrid preconditioner; see the module docs.
#[derive(Debug, Clone)]
pub struct Multigrid {
    line: usize,
    coarsen: [bool; 3],
    levels: Vec<Level>,
    /// Symmetric sweeps on the coarsest level.
    coarse_sweeps: usize,
}

impl Multigrid {
    /// Levels for `grid`; lines along the direction of the smallest cell size.
    pub fn new(grid: &Grid) -> Multigrid {
        let mut line = 0;
        for d in 1..3 {
            if grid.h[d] < grid.h[line] || (grid.h[d] == grid.h[line] && grid.n[d] < grid.n[line]) {
                line = d;
            }
        }
        let coarsen = [line != 0, line != 1, line != 2];
        let mut levels = vec![Level::new(grid.n)];
        loop {
            let n = levels.last().unwrap().n;
            if (0..3).all(|d| !coarsen[d] || n[d] == 1) {
                break;
            }
            let nc = std::array::from_fn(|d| if coarsen[d] { n[d].div_ceil(2) } else { n[d] });
            levels.push(Level::new(nc));
        }
        Multigrid {
            line,
            coarsen,
            levels,
            coarse_sweeps: 2,
        }
    }

    /// Number of levels (for reports).
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Copy the operator's coefficients and build the coarse levels.
    pub fn update(&mut self, grid: &Grid, op: &FaceLaplacian) {
        {
            let l0 = &mut self.levels[0];
            let n = grid.n;
            // Row by row: the face coefficients of the row's cells (0 on
            // boundary faces), as slices of the padded fields.
            for k in 0..n[2] {
                for j in 0..n[1] {
                    let c0 = n[0] * (j + n[1] * k);
                    let f0 = grid.idx(0, j as isize, k as isize);
                    let jk = [j, k];
                    for d in 0..3 {
                        let s = grid.stride(d);
                        let (lo, hi) = (&mut l0.clo[d][c0..c0 + n[0]], &mut l0.chi[d][c0..c0 + n[0]]);
                        let (cf, cn) = (&op.coef[d][f0..f0 + n[0]], &op.coef[d][f0 + s..f0 + s + n[0]]);
                        if d == 0 {
                            for i in 0..n[0] {
                                lo[i] = if i > 0 { cf[i] } else { 0.0 };
                                hi[i] = if i + 1 < n[0] { cn[i] } else { 0.0 };
                            }
                        } else {
                            let (has_lo, has_hi) = (jk[d - 1] > 0, jk[d - 1] + 1 < n[d]);
                            for i in 0..n[0] {
                                lo[i] = if has_lo { cf[i] } else { 0.0 };
                                hi[i] = if has_hi { cn[i] } else { 0.0 };
                            }
                        }
                    }
                }
            }
            // Dirichlet boundary faces.
            for s in Side::ALL {
                let d = s.dir();
                let (a, b) = crate::grid::others(d);
                for q in 0..n[b] {
                    for r in 0..n[a] {
                        let v = op.bface[s.index()][r + n[a] * q];
                        if v == 0.0 {
                            continue;
                        }
                        let mut ijk = [0usize; 3];
                        ijk[a] = r;
                        ijk[b] = q;
                        ijk[d] = if s.is_hi() { n[d] - 1 } else { 0 };
                        let c = ijk[0] + n[0] * (ijk[1] + n[1] * ijk[2]);
                        if s.is_hi() {
                            l0.chi[d][c] += v;
                        } else {
                            l0.clo[d][c] += v;
                        }
                    }
                }
            }
        }
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            let (f, c) = (&fine[l - 1], &mut coarse[0]);
            for d in 0..3 {
                c.clo[d].iter_mut().for_each(|v| *v = 0.0);
                c.chi[d].iter_mut().for_each(|v| *v = 0.0);
            }
            let coarsen = self.coarsen;
            let (cclo, cchi) = (&mut c.clo, &mut c.chi);
            f.for_each_with_coarse(coarsen, c.n, |cf, ijk, cc| {
                for d in 0..3 {
                    let (w, lo_on, hi_on) = if self.coarsen[d] {
                        (0.5, ijk[d] % 2 == 0, ijk[d] % 2 == 1 || ijk[d] + 1 == f.n[d])
                    } else {
                        (1.0, true, true)
                    };
                    if lo_on {
                        cclo[d][cc] += w * f.clo[d][cf];
                    }
                    if hi_on {
                        cchi[d][cc] += w * f.chi[d][cf];
                    }
                }
            });
        }
        let line = self.line;
        for l in &mut self.levels {
            l.factor(line);
        }
    }

    fn vcycle(&mut self, l: usize) {
        let line = self.line;
        let last = self.levels.len() - 1;
        self.levels[l].x.iter_mut().for_each(|v| *v = 0.0);
        if l == last {
            let lv = &mut self.levels[l];
            for _ in 0..self.coarse_sweeps {
                lv.sweep(line, 0);
                lv.sweep(line, 1);
                lv.sweep(line, 1);
                lv.sweep(line, 0);
            }
            return;
        }
        {
            let lv = &mut self.levels[l];
            lv.sweep(line, 0);
            lv.sweep(line, 1);
            lv.residual();
        }
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&fine[l], &mut coarse[0]);
            restrict(f, self.coarsen, c.n, &mut c.b);
        }
        self.vcycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &coarse[0]);
            prolong(f, self.coarsen, c);
        }
        let lv = &mut self.levels[l];
        lv.sweep(line, 1);
        lv.sweep(line, 0);
    }
}

/// One row of a level for [`Level::residual`]: the fields, the row's first
/// cell and the level's strides.
struct RowArgs<'a> {
    x: &'a [f64],
    b: &'a [f64],
    cl: [&'a [f64]; 3],
    ch: [&'a [f64]; 3],
    /// [`Level::rdiag`].
    dg: &'a [f64],
    row: usize,
    n0: usize,
    s1: usize,
    s2: usize,
}

/// `out[i] = b - A x` along one row; `JLO` .. `KHI` say which of the
/// neighbours across exist, the x-neighbours are tested by position.
#[inline(always)]
fn residual_row<const JLO: bool, const JHI: bool, const KLO: bool, const KHI: bool>(a: &RowArgs, out: &mut [f64]) {
    let n0 = a.n0;
    let r = a.row..a.row + n0;
    let (x, b) = (&a.x[r.clone()], &a.b[r.clone()]);
    let (cl0, cl1, cl2) = (&a.cl[0][r.clone()], &a.cl[1][r.clone()], &a.cl[2][r.clone()]);
    let (ch0, ch1, ch2) = (&a.ch[0][r.clone()], &a.ch[1][r.clone()], &a.ch[2][r.clone()]);
    let dg = &a.dg[r.clone()];
    let nb = |o: isize, on: bool| -> &[f64] {
        if on {
            let s = (a.row as isize + o) as usize;
            &a.x[s..s + n0]
        } else {
            &a.x[a.row..a.row + n0]
        }
    };
    let (xs, xn) = (nb(-(a.s1 as isize), JLO), nb(a.s1 as isize, JHI));
    let (xb, xt) = (nb(-(a.s2 as isize), KLO), nb(a.s2 as isize, KHI));
    let out = &mut out[..n0];
    // A macro rather than a closure, so that the flags fold at each use.
    macro_rules! cell {
        ($i:expr, $ilo:expr, $ihi:expr) => {{
            let i = $i;
            let mut ax = dg[i] * x[i];
            if $ilo {
                ax -= cl0[i] * x[i - 1];
            }
            if $ihi {
                ax -= ch0[i] * x[i + 1];
            }
            if JLO {
                ax -= cl1[i] * xs[i];
            }
            if JHI {
                ax -= ch1[i] * xn[i];
            }
            if KLO {
                ax -= cl2[i] * xb[i];
            }
            if KHI {
                ax -= ch2[i] * xt[i];
            }
            b[i] - ax
        }};
    }
    if n0 == 1 {
        out[0] = cell!(0, false, false);
        return;
    }
    out[0] = cell!(0, false, true);
    for (i, o) in out.iter_mut().enumerate().take(n0 - 1).skip(1) {
        *o = cell!(i, true, true);
    }
    out[n0 - 1] = cell!(n0 - 1, true, false);
}

/// One level's fields for the rows of [`Level::sweep_y`]: `x` and `t`
/// through raw pointers (other planes read and write other cells of them
/// at the same time; see there), the rest shared.
struct SweepArgs<'a> {
    x: SyncPtr,
    t: SyncPtr,
    b: &'a [f64],
    inv: &'a [f64],
    cp: &'a [f64],
    cl: [&'a [f64]; 3],
    /// The high faces in x and z.
    ch: [&'a [f64]; 2],
    n0: usize,
    s1: usize,
    s2: usize,
}

/// The forward elimination of the colour cells `i0, i0 + 2, ...` of one
/// row: `t = (b + off-line neighbours - lower t_prev) / pivot`. `JLO`: the
/// row has a previous one in the line; `KLO`, `KHI`: planes below and
/// above. The ends of the row are peeled off (their x-neighbour tests).
#[inline(always)]
fn sweep_fwd_row<const JLO: bool, const KLO: bool, const KHI: bool>(a: &SweepArgs, row: usize, i0: usize) {
    let n0 = a.n0;
    if i0 >= n0 {
        return;
    }
    let len = a.b.len();
    let (x, t) = (a.x, a.t);
    let (s1, s2) = (a.s1, a.s2);
    // Every index below lies in row .. row + n0, or one line (s1) or one
    // plane (s2) away from it where the flags say that line or plane exists.
    assert!(row + n0 <= len && (!JLO || row >= s1) && (!KLO || row >= s2) && (!KHI || row + n0 + s2 <= len));
    assert!(a.cl.iter().chain(&a.ch).chain([&a.inv]).all(|v| v.len() == len));
    // SAFETY (all unchecked reads here): in bounds by the asserts above;
    // x may be written by other planes at other cells (see Level::sweep_y).
    let rd = |c: usize| unsafe { *x.0.add(c) };
    let at = |v: &[f64], c: usize| unsafe { *v.get_unchecked(c) };
    let [cl0, cl1, cl2] = a.cl;
    let [ch0, ch2] = a.ch;
    // A macro rather than a closure: the body must be inlined at each of
    // its four uses for the flags to fold.
    macro_rules! cell {
        ($i:expr, $ilo:expr, $ihi:expr) => {{
            let c = row + $i;
            let mut s = at(a.b, c);
            if $ilo {
                s += at(cl0, c) * rd(c - 1);
            }
            if $ihi {
                s += at(ch0, c) * rd(c + 1);
            }
            if KLO {
                s += at(cl2, c) * rd(c - s2);
            }
            if KHI {
                s += at(ch2, c) * rd(c + s2);
            }
            let lower = if JLO { -at(cl1, c) } else { 0.0 };
            // SAFETY: in bounds (the asserts above), and t at this plane
            // is the calling plane's alone.
            let prev = if JLO { unsafe { *t.0.add(c - s1) } } else { 0.0 };
            unsafe { *t.0.add(c) = (s - lower * prev) * at(a.inv, c) };
        }};
    }
    let last = i0 + 2 * ((n0 - 1 - i0) / 2);
    if last == i0 {
        cell!(i0, i0 > 0, i0 + 1 < n0);
        return;
    }
    cell!(i0, i0 > 0, true);
    let mut i = i0 + 2;
    while i < last {
        cell!(i, true, true);
        i += 2;
    }
    cell!(last, true, last + 1 < n0);
}

/// The back substitution of the colour cells of one row:
/// `x = t - c' x_next`; `JHI`: the row has a next one in the line.
#[inline(always)]
fn sweep_back_row<const JHI: bool>(a: &SweepArgs, row: usize, i0: usize) {
    let len = a.b.len();
    let (x, t) = (a.x, a.t);
    let mut i = i0;
    while i < a.n0 {
        let c = row + i;
        let cpc = a.cp[c];
        // SAFETY: c < len (cp and b have the level's length, asserted by
        // the index above); x and t at this row's colour cells belong to
        // the calling plane (see Level::sweep_y).
        unsafe {
            let next = if JHI {
                assert!(c + a.s1 < len);
                *x.0.add(c + a.s1)
            } else {
                0.0
            };
            *x.0.add(c) = *t.0.add(c) - cpc * next;
        }
        i += 2;
    }
}

/// The children of coarse index `ic` along a direction of `n` fine cells.
#[inline]
fn children(coarsened: bool, ic: usize, n: usize) -> std::ops::Range<usize> {
    if coarsened {
        2 * ic..(2 * ic + 2).min(n)
    } else {
        ic..ic + 1
    }
}

/// Restriction: each coarse cell sums its fine residuals, gathered in the
/// fine cells' storage order (the order of the serial scatter, so the same
/// sums), by coarse z-planes in parallel on large levels.
fn restrict(f: &Level, coarsen: [bool; 3], cn: [usize; 3], b: &mut [f64]) {
    let [n0, n1, n2] = f.n;
    let [_, s1, s2] = f.stride;
    let plane = |(kc, bp): (usize, &mut [f64])| {
        if coarsen == [true, false, true] {
            restrict_xz_plane(f, kc, cn, bp);
            return;
        }
        for jc in 0..cn[1] {
            for ic in 0..cn[0] {
                let mut s = 0.0;
                for k in children(coarsen[2], kc, n2) {
                    for j in children(coarsen[1], jc, n1) {
                        for i in children(coarsen[0], ic, n0) {
                            s += f.r[i + j * s1 + k * s2];
                        }
                    }
                }
                bp[ic + cn[0] * jc] = s;
            }
        }
    };
    let cplane = cn[0] * cn[1];
    if f.len() < PAR_LEVEL {
        b.chunks_mut(cplane).enumerate().for_each(plane);
    } else {
        b.par_chunks_mut(cplane).enumerate().for_each(plane);
    }
}

/// [`restrict`]'s coarse plane `kc` when x and z are coarsened (lines
/// along y, the riser's case): a coarse cell's children are fine cells
/// `2 ic`, `2 ic + 1` of the y-row in planes `2 kc`, `2 kc + 1`, where they
/// exist. The same sums in the same order as the general loops (plane by
/// plane, x fastest, from 0.0), without their per-cell range set-up.
fn restrict_xz_plane(f: &Level, kc: usize, cn: [usize; 3], bp: &mut [f64]) {
    let [n0, _, n2] = f.n;
    let [_, s1, s2] = f.stride;
    let (k0, k1) = (2 * kc, 2 * kc + 1);
    let pairs = n0 / 2;
    for jc in 0..cn[1] {
        let r0 = &f.r[jc * s1 + k0 * s2..][..n0];
        let out = &mut bp[cn[0] * jc..][..cn[0]];
        if k1 < n2 {
            let r1 = &f.r[jc * s1 + k1 * s2..][..n0];
            for (ic, o) in out[..pairs].iter_mut().enumerate() {
                let i = 2 * ic;
                let mut s = 0.0;
                s += r0[i];
                s += r0[i + 1];
                s += r1[i];
                s += r1[i + 1];
                *o = s;
            }
            if n0 % 2 == 1 {
                let mut s = 0.0;
                s += r0[n0 - 1];
                s += r1[n0 - 1];
                out[pairs] = s;
            }
        } else {
            for (ic, o) in out[..pairs].iter_mut().enumerate() {
                let i = 2 * ic;
                let mut s = 0.0;
                s += r0[i];
                s += r0[i + 1];
                *o = s;
            }
            if n0 % 2 == 1 {
                let mut s = 0.0;
                s += r0[n0 - 1];
                out[pairs] = s;
            }
        }
    }
}

/// Prolongation: every fine cell adds its coarse cell's correction, by fine
/// z-planes in parallel on large levels.
fn prolong(f: &mut Level, coarsen: [bool; 3], c: &Level) {
    let [n0, n1, _] = f.n;
    let s2 = f.stride[2];
    let m = |d: usize, i: usize| if coarsen[d] { i / 2 } else { i };
    let cn = c.n;
    let parallel = f.len() >= PAR_LEVEL;
    let plane = |(k, xp): (usize, &mut [f64])| {
        for j in 0..n1 {
            let crow = cn[0] * (m(1, j) + cn[1] * m(2, k));
            for i in 0..n0 {
                xp[i + n0 * j] += c.x[crow + m(0, i)];
            }
        }
    };
    if parallel {
        f.x.par_chunks_mut(s2).enumerate().for_each(plane);
    } else {
        f.x.chunks_mut(s2).enumerate().for_each(plane);
    }
}

impl Preconditioner for Multigrid {
    fn apply(&mut self, grid: &Grid, r: &[f64], z: &mut [f64]) {
        let n = grid.n;
        {
            let b = &mut self.levels[0].b;
            for k in 0..n[2] {
                for j in 0..n[1] {
                    let row = grid.idx(0, j as isize, k as isize);
                    let c0 = n[0] * (j + n[1] * k);
                    b[c0..c0 + n[0]].copy_from_slice(&r[row..row + n[0]]);
                }
            }
        }
        self.vcycle(0);
        let x = &self.levels[0].x;
        for k in 0..n[2] {
            for j in 0..n[1] {
                let row = grid.idx(0, j as isize, k as isize);
                let c0 = n[0] * (j + n[1] * k);
                z[row..row + n[0]].copy_from_slice(&x[c0..c0 + n[0]]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::{pcg, KrylovWork, Operator, PlaneTransform, SolverParams};

    /// The riser pressure operator with a part-side outlet and a lateral
    /// coefficient variation: MG-PCG converges in far fewer iterations than
    /// the plane transform, to the same solution.
    #[test]
    fn riser_operator_with_side_outlet() {
        let g = Grid::new([28, 5, 160], [0.07, 0.006, 0.4], [0.0; 3]);
        let mut op = FaceLaplacian::new(&g, [false; 3]);
        for d in 0..3 {
            let mut bx = g.cell_box();
            bx.lo[d] = 1;
            g.for_each_in(&bx, |i, _, k, f| {
                let e = 0.7 + 0.3 * ((i as f64 * 0.4).sin() * (k as f64 * 0.1).cos()).abs();
                op.coef[d][f] = e * e / (g.h[d] * g.h[d]);
            });
        }
        for k in 140..160 {
            for j in 0..5 {
                op.bface[0][j + 5 * k] = 2.0 / (g.h[0] * g.h[0]);
            }
        }
        op.finish(&g);
        assert!(!op.singular());
        let mut b = g.field();
        g.for_each_cell(|i, j, k, c| b[c] = ((i * 31 + j * 17 + k * 7) % 13) as f64 - 6.0);
        let params = SolverParams {
            rel_tol: 1e-10,
            abs_tol: 1e-300,
            max_iter: 2000,
        };
        let mut w = KrylovWork::new(&g);
        let mut mg = Multigrid::new(&g);
        assert_eq!(mg.line, 1);
        mg.update(&g, &op);
        let mut x1 = g.field();
        let i1 = pcg(&g, &op, &mut mg, &mut b.clone(), &mut x1, &params, &mut w).unwrap();
        let mut pt = PlaneTransform::new(&g, [false; 3]);
        pt.update(&g, &op);
        let mut x2 = g.field();
        let i2 = pcg(&g, &op, &mut pt, &mut b.clone(), &mut x2, &params, &mut w).unwrap();
        let mut diff: f64 = 0.0;
        let mut scale: f64 = 0.0;
        g.for_each_cell(|_, _, _, c| {
            diff = diff.max((x1[c] - x2[c]).abs());
            scale = scale.max(x2[c].abs());
        });
        assert!(diff <= 1e-7 * scale, "solutions differ: {diff} of {scale}");
        eprintln!("multigrid {} iterations, plane transform {}", i1.iterations, i2.iterations);
        assert!(i1.iterations < i2.iterations, "multigrid {i1:?} plane transform {i2:?}");
        assert!(i1.iterations <= 25, "{i1:?}");
    }

    /// Lines along x and along z (the general sweep): MG-PCG reaches the
    /// plane-transform solution with a Dirichlet patch on one side.
    #[test]
    fn lines_along_x_and_z() {
        for (n, ext, line) in [([6, 10, 12], [0.003, 0.02, 0.024], 0), ([10, 8, 6], [0.02, 0.016, 0.003], 2)] {
            let g = Grid::new(n, ext, [0.0; 3]);
            let mut op = FaceLaplacian::new(&g, [false; 3]);
            for d in 0..3 {
                let mut bx = g.cell_box();
                bx.lo[d] = 1;
                g.for_each_in(&bx, |i, j, k, f| {
                    op.coef[d][f] = (1.0 + 0.1 * ((i + 2 * j + 3 * k) % 5) as f64) / (g.h[d] * g.h[d])
                });
            }
            // Dirichlet on part of the y_hi side.
            for (q, v) in op.bface[3].iter_mut().enumerate() {
                if q % 3 == 0 {
                    *v = 2.0 / (g.h[1] * g.h[1]);
                }
            }
            op.finish(&g);
            let mut b = g.field();
            g.for_each_cell(|i, j, k, c| b[c] = ((i * 5 + j * 3 + k * 7) % 11) as f64 - 5.0);
            let params = SolverParams {
                rel_tol: 1e-10,
                abs_tol: 1e-300,
                max_iter: 2000,
            };
            let mut w = KrylovWork::new(&g);
            let mut mg = Multigrid::new(&g);
            assert_eq!(mg.line, line);
            mg.update(&g, &op);
            let mut x1 = g.field();
            let i1 = pcg(&g, &op, &mut mg, &mut b.clone(), &mut x1, &params, &mut w).unwrap();
            let mut pt = PlaneTransform::new(&g, [false; 3]);
            pt.update(&g, &op);
            let mut x2 = g.field();
            pcg(&g, &op, &mut pt, &mut b.clone(), &mut x2, &params, &mut w).unwrap();
            let (mut diff, mut scale): (f64, f64) = (0.0, 0.0);
            g.for_each_cell(|_, _, _, c| {
                diff = diff.max((x1[c] - x2[c]).abs());
                scale = scale.max(x2[c].abs());
            });
            assert!(diff <= 1e-7 * scale, "line {line}: solutions differ by {diff} of {scale}");
            assert!(i1.iterations <= 25, "line {line}: {i1:?}");
        }
    }

    /// All-Neumann (singular) operator: PCG with MG converges.
    #[test]
    fn singular_operator() {
        let g = Grid::new([12, 4, 30], [0.03, 0.004, 0.075], [0.0; 3]);
        let mut op = FaceLaplacian::new(&g, [false; 3]);
        for d in 0..3 {
            let mut bx = g.cell_box();
            bx.lo[d] = 1;
            g.for_each_in(&bx, |_, _, _, f| op.coef[d][f] = 1.0 / (g.h[d] * g.h[d]));
        }
        op.finish(&g);
        assert!(op.singular());
        let mut b = g.field();
        g.for_each_cell(|i, j, k, c| b[c] = ((i * 7 + j * 3 + k) % 5) as f64);
        let mut mg = Multigrid::new(&g);
        mg.update(&g, &op);
        let mut x = g.field();
        let mut w = KrylovWork::new(&g);
        let params = SolverParams {
            rel_tol: 1e-10,
            ..Default::default()
        };
        let info = pcg(&g, &op, &mut mg, &mut b, &mut x, &params, &mut w).unwrap();
        eprintln!("singular: multigrid {} iterations", info.iterations);
        assert!(info.iterations <= 30, "{info:?}");
    }
}
