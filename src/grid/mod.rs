//! Staggered (MAC) Cartesian grid: index arithmetic, fields, boundary patches.
//!
//! All index arithmetic of the gas phase lives here. A grid has `n = [nx, ny, nz]`
//! cells of uniform spacing `h` per direction (m). Every field, cell-centred or
//! face-centred, is a flat `Vec<f64>` ([`Field`]) of the same padded shape:
//! `NG` ghost layers on each side and one extra layer on the high side, so that
//! - cell `(i, j, k)`, `i in -NG..nx+NG`, is the cell centred at
//!   `origin + ((i + 1/2) hx, (j + 1/2) hy, (k + 1/2) hz)`;
//! - x-face `(i, j, k)` is the face at `x = origin_x + i hx` between cells
//!   `(i-1, j, k)` and `(i, j, k)` (its low face of cell `i`); y- and z-faces alike.
//!
//! A neighbour in direction `d` is always `idx ± stride(d)`, for cell and
//! face fields alike, so the stencils of `gas` and `linsolve` need no other
//! index arithmetic.
//!
//! Boundaries: each of the six sides has a default wall (no-slip or free-slip)
//! or is periodic (both sides of a direction); rectangular [`Patch`]es on a side
//! override the wall with a velocity inflow or a prescribed-pressure outflow.
//! [`Boundaries::face_bc`] tells, per boundary face, which condition applies.

/// Ghost layers on each side (Barton's scheme needs the far-upstream cell).
pub const NG: usize = 2;

/// A field on the padded grid (cell- or face-centred, see the module docs).
pub type Field = Vec<f64>;

/// A uniform Cartesian grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells per direction.
    pub n: [usize; 3],
    /// Cell size per direction, m.
    pub h: [f64; 3],
    /// Low corner of the domain, m.
    pub origin: [f64; 3],
    /// Padded extent per direction: `n + 2 NG + 1`.
    m: [usize; 3],
    stride: [usize; 3],
}

impl Grid {
    /// A grid of `n` cells spanning `extent` (m) from `origin` (m).
    pub fn new(n: [usize; 3], extent: [f64; 3], origin: [f64; 3]) -> Grid {
        let m = [n[0] + 2 * NG + 1, n[1] + 2 * NG + 1, n[2] + 2 * NG + 1];
        let h = [extent[0] / n[0] as f64, extent[1] / n[1] as f64, extent[2] / n[2] as f64];
        Grid {
            n,
            h,
            origin,
            m,
            stride: [1, m[0], m[0] * m[1]],
        }
    }

    /// Length of a padded field.
    #[inline]
    pub fn len(&self) -> usize {
        self.m[0] * self.m[1] * self.m[2]
    }

    /// Length of one padded z-plane (the flat layout is z-major: plane `k`
    /// with its ghosts is one contiguous run of this length).
    #[inline]
    pub fn plane(&self) -> usize {
        self.m[0] * self.m[1]
    }

    /// Always false (a grid has at least one cell); for clippy's sake.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// A zero field.
    pub fn field(&self) -> Field {
        vec![0.0; self.len()]
    }

    /// A field of constant value.
    pub fn field_const(&self, v: f64) -> Field {
        vec![v; self.len()]
    }

    /// Flat index of cell or face `(i, j, k)` (ghosts allowed: `-NG..n+NG`).
    #[inline]
    pub fn idx(&self, i: isize, j: isize, k: isize) -> usize {
        let g = NG as isize;
        ((i + g) as usize) + self.m[0] * (((j + g) as usize) + self.m[1] * ((k + g) as usize))
    }

    /// `(i, j, k)` of a flat index.
    #[inline]
    pub fn ijk(&self, idx: usize) -> [isize; 3] {
        let g = NG as isize;
        let i = idx % self.m[0];
        let j = (idx / self.m[0]) % self.m[1];
        let k = idx / (self.m[0] * self.m[1]);
        [i as isize - g, j as isize - g, k as isize - g]
    }

    /// Index offset of the neighbour in direction `d`.
    #[inline]
    pub fn stride(&self, d: usize) -> usize {
        self.stride[d]
    }

    /// Number of interior cells.
    pub fn n_cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Cell volume, m^3.
    pub fn cell_volume(&self) -> f64 {
        self.h[0] * self.h[1] * self.h[2]
    }

    /// Area of a face normal to `d`, m^2.
    pub fn face_area(&self, d: usize) -> f64 {
        let (a, b) = others(d);
        self.h[a] * self.h[b]
    }

    /// Domain extent per direction, m.
    pub fn extent(&self) -> [f64; 3] {
        [
            self.h[0] * self.n[0] as f64,
            self.h[1] * self.n[1] as f64,
            self.h[2] * self.n[2] as f64,
        ]
    }

    /// Centre of cell `(i, j, k)`, m.
    pub fn cell_centre(&self, i: isize, j: isize, k: isize) -> [f64; 3] {
        let c = [i, j, k];
        std::array::from_fn(|d| self.origin[d] + (c[d] as f64 + 0.5) * self.h[d])
    }

    /// Centre of face `(i, j, k)` normal to `d`, m.
    pub fn face_centre(&self, d: usize, i: isize, j: isize, k: isize) -> [f64; 3] {
        let mut x = self.cell_centre(i, j, k);
        x[d] -= 0.5 * self.h[d];
        x
    }

    /// Call `f(i, j, k, idx)` for every interior cell, `i` fastest.
    #[inline]
    pub fn for_each_cell(&self, mut f: impl FnMut(isize, isize, isize, usize)) {
        for k in 0..self.n[2] as isize {
            for j in 0..self.n[1] as isize {
                let row = self.idx(0, j, k);
                for i in 0..self.n[0] as isize {
                    f(i, j, k, row + i as usize);
                }
            }
        }
    }

    /// Call `f(i, j, k, idx)` over the box `lo..hi` (index space, ghosts allowed).
    #[inline]
    pub fn for_each_in(&self, b: &IndexBox, mut f: impl FnMut(isize, isize, isize, usize)) {
        for k in b.lo[2]..b.hi[2] {
            for j in b.lo[1]..b.hi[1] {
                let row = self.idx(0, j, k) as isize;
                for i in b.lo[0]..b.hi[0] {
                    f(i, j, k, (row + i) as usize);
                }
            }
        }
    }

    /// `y[c] = f(c, y[c])` over the box, by z-planes in parallel when the
    /// box holds at least `par_min` entries (each entry is computed by the
    /// same expression either way: the same bits for any thread count).
    pub fn par_update_in(&self, b: &IndexBox, par_min: usize, y: &mut [f64], f: impl Fn(usize, f64) -> f64 + Sync) {
        let plane = self.plane();
        let body = |(kk, yp): (usize, &mut [f64])| {
            let k = kk as isize - NG as isize;
            if k < b.lo[2] || k >= b.hi[2] {
                return;
            }
            let base = kk * plane;
            for j in b.lo[1]..b.hi[1] {
                let row = self.idx(0, j, k) as isize;
                for i in b.lo[0]..b.hi[0] {
                    let c = (row + i) as usize;
                    yp[c - base] = f(c, yp[c - base]);
                }
            }
        };
        if b.count() < par_min {
            y.chunks_mut(plane).enumerate().for_each(body);
        } else {
            use rayon::prelude::*;
            y.par_chunks_mut(plane).enumerate().for_each(body);
        }
    }

    /// `f(i, j, k, idx, out)` over the box, by z-planes in parallel when the
    /// box holds at least `par_min` entries. `out` reads and writes the
    /// `N` arrays, each call at the cells of its own z-plane only (checked:
    /// an index outside the plane panics). Each entry is computed by the same
    /// expression either way: the same bits for any thread count.
    pub fn par_for_each_in<const N: usize>(
        &self,
        b: &IndexBox,
        par_min: usize,
        arrays: [&mut [f64]; N],
        f: impl Fn(isize, isize, isize, usize, &mut PlaneOut<N>) + Sync,
    ) {
        let len = self.len();
        assert!(
            arrays.iter().all(|a| a.len() == len),
            "par_for_each_in: arrays of the grid's length"
        );
        let ptrs = arrays.map(|a| SyncPtr(a.as_mut_ptr()));
        let plane = self.plane();
        let body = |k: isize| {
            let kk = (k + NG as isize) as usize;
            let mut out = PlaneOut {
                ptrs,
                lo: kk * plane,
                hi: (kk + 1) * plane,
            };
            for j in b.lo[1]..b.hi[1] {
                let row = self.idx(0, j, k) as isize;
                for i in b.lo[0]..b.hi[0] {
                    f(i, j, k, (row + i) as usize, &mut out);
                }
            }
        };
        if b.count() < par_min {
            (b.lo[2]..b.hi[2]).for_each(body);
        } else {
            use rayon::prelude::*;
            (b.lo[2]..b.hi[2]).into_par_iter().for_each(body);
        }
    }

    /// A row-wise pass over the box, by z-planes in parallel when the box
    /// holds at least `par_min` entries: `f(c0, rows, sums)` for every
    /// x-row of the box, where `c0` is the flat index of the row's first
    /// entry, `rows[a]` the row `c0..c0 + len` of `arrays[a]` (`len` the
    /// box's extent in x) and `sums` the plane's `M` accumulators, which
    /// start at 0 in every plane. Returns the plane sums added in plane
    /// order. Rows run in j order within a plane, so a sum accumulated
    /// entry by entry in `f` is added in the same order as a cell-by-cell
    /// loop over the plane: the same bits for any thread count, and the
    /// same as [`crate::linsolve::dot`]. Slices let the compiler drop the
    /// per-entry bounds checks and vectorise the rows.
    pub fn par_rows<const N: usize, const M: usize>(
        &self,
        b: &IndexBox,
        par_min: usize,
        arrays: [&mut [f64]; N],
        f: impl Fn(usize, &mut [&mut [f64]; N], &mut [f64; M]) + Sync,
    ) -> [f64; M] {
        let len = self.len();
        assert!(arrays.iter().all(|a| a.len() == len), "par_rows: arrays of the grid's length");
        let g = NG as isize;
        assert!(
            (0..3).all(|d| b.hi[d] <= b.lo[d] || (b.lo[d] >= -g && b.hi[d] <= self.m[d] as isize - g)),
            "par_rows: box outside the padded grid"
        );
        let ptrs = arrays.map(|a| SyncPtr(a.as_mut_ptr()));
        let plane = self.plane();
        let n0 = (b.hi[0] - b.lo[0]).max(0) as usize;
        let body = |k: isize| -> [f64; M] {
            let kk = (k + g) as usize;
            let base = kk * plane;
            // SAFETY: plane kk lies inside every array (checked above), and
            // each call of `body` has a plane of its own.
            let mut planes: [&mut [f64]; N] = ptrs.map(|p| unsafe { std::slice::from_raw_parts_mut(p.0.add(base), plane) });
            let mut sums = [0.0; M];
            for j in b.lo[1]..b.hi[1] {
                let c0 = (self.idx(0, j, k) as isize + b.lo[0]) as usize;
                let off = c0 - base;
                let mut rows = planes.each_mut().map(|p| &mut p[off..off + n0]);
                f(c0, &mut rows, &mut sums);
            }
            sums
        };
        let add = |mut a: [f64; M], x: &[f64; M]| {
            for m in 0..M {
                a[m] += x[m];
            }
            a
        };
        if b.count() < par_min {
            let mut acc = [0.0; M];
            for k in b.lo[2]..b.hi[2] {
                acc = add(acc, &body(k));
            }
            acc
        } else {
            use rayon::prelude::*;
            let parts: Vec<[f64; M]> = (b.lo[2]..b.hi[2]).into_par_iter().map(body).collect();
            parts.iter().fold([0.0; M], add)
        }
    }

    /// The box of interior cells.
    pub fn cell_box(&self) -> IndexBox {
        IndexBox {
            lo: [0; 3],
            hi: [self.n[0] as isize, self.n[1] as isize, self.n[2] as isize],
        }
    }

    /// Copy ghost entries across periodic directions (`x[i] = x[i mod n]`),
    /// for cell and face fields alike (face `n_d` is the ghost copy of face 0).
    pub fn sync_periodic(&self, x: &mut [f64], periodic: [bool; 3]) {
        let g = NG as isize;
        for d in 0..3 {
            if !periodic[d] {
                continue;
            }
            let n = self.n[d] as isize;
            let (a, b) = others(d);
            let ghosts = (-g..0).chain(n..n + g + 1);
            for gi in ghosts {
                let src = gi.rem_euclid(n);
                for q in -g..self.n[b] as isize + g + 1 {
                    for p in -g..self.n[a] as isize + g + 1 {
                        let mut dst = [0isize; 3];
                        dst[d] = gi;
                        dst[a] = p;
                        dst[b] = q;
                        let mut s = dst;
                        s[d] = src;
                        x[self.idx(dst[0], dst[1], dst[2])] = x[self.idx(s[0], s[1], s[2])];
                    }
                }
            }
        }
    }

    /// Fill the ghost cells of a cell field by mirroring (zero normal gradient)
    /// across non-periodic sides and by wrapping across periodic ones.
    pub fn fill_ghosts_mirror(&self, x: &mut [f64], periodic: [bool; 3]) {
        let g = NG as isize;
        // Directions in order (y and z copy the x-ghosts that x wrote);
        // within a direction no copy reads what another writes, so the y
        // and z layers go as whole rows.
        for d in 0..3 {
            if periodic[d] {
                continue;
            }
            let n = self.n[d] as isize;
            let (a, b) = others(d);
            for layer in 0..g {
                for (dst_d, src_d) in [(-1 - layer, layer), (n + layer, n - 1 - layer)] {
                    for q in -g..self.n[b] as isize + g {
                        if d == 0 {
                            for p in -g..self.n[a] as isize + g {
                                let row = self.idx(0, p, q) as isize;
                                x[(row + dst_d) as usize] = x[(row + src_d) as usize];
                            }
                        } else {
                            // a = 0: the row from x = -NG to n_x + NG - 1.
                            let (mut dst, mut s) = ([-g, 0, 0], [-g, 0, 0]);
                            dst[d] = dst_d;
                            dst[b] = q;
                            s[d] = src_d;
                            s[b] = q;
                            let (di, si) = (self.idx(dst[0], dst[1], dst[2]), self.idx(s[0], s[1], s[2]));
                            let len = self.n[0] + 2 * NG;
                            x.copy_within(si..si + len, di);
                        }
                    }
                }
            }
        }
        self.sync_periodic(x, periodic);
    }

    /// Sum of a cell field over the interior, in a fixed order.
    pub fn sum_cells(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        self.for_each_cell(|_, _, _, c| s += x[c]);
        s
    }
}

/// The interior cell of a grid (`origin`, `h` in m, `n` cells) holding `x`
/// (m), clamped to the grid (a point outside it gets the nearest cell).
#[inline]
pub fn cell_of(origin: [f64; 3], h: [f64; 3], n: [usize; 3], x: &[f64; 3]) -> [usize; 3] {
    std::array::from_fn(|d| (((x[d] - origin[d]) / h[d]).floor().max(0.0) as usize).min(n[d] - 1))
}

/// The two directions other than `d`, in increasing order.
#[inline]
pub fn others(d: usize) -> (usize, usize) {
    match d {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// A box `lo..hi` in index space (per direction, `hi` exclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IndexBox {
    pub lo: [isize; 3],
    pub hi: [isize; 3],
}

impl IndexBox {
    /// Number of entries.
    pub fn count(&self) -> usize {
        (0..3).map(|d| (self.hi[d] - self.lo[d]).max(0) as usize).product()
    }
}

/// A raw pointer that may cross threads, for the parallel loops that write
/// disjoint entries of one array ([`Grid::par_for_each_in`], the coupling's
/// slab scatter, the multigrid's line sweeps); each user says why its
/// threads' entries are disjoint.
#[derive(Clone, Copy)]
pub(crate) struct SyncPtr(pub(crate) *mut f64);
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

/// Access to the arrays of [`Grid::par_for_each_in`] within one z-plane.
pub struct PlaneOut<const N: usize> {
    ptrs: [SyncPtr; N],
    lo: usize,
    hi: usize,
}

impl<const N: usize> PlaneOut<N> {
    /// `arrays[a][c]`, `c` in this plane.
    #[inline(always)]
    pub fn get(&self, a: usize, c: usize) -> f64 {
        assert!(c >= self.lo && c < self.hi, "index {c} outside the plane {}..{}", self.lo, self.hi);
        // SAFETY: in bounds (the plane lies inside every array), and only
        // this call's thread touches this plane of the arrays.
        unsafe { *self.ptrs[a].0.add(c) }
    }
    /// `arrays[a][c] = v`, `c` in this plane.
    #[inline(always)]
    pub fn set(&mut self, a: usize, c: usize, v: f64) {
        assert!(c >= self.lo && c < self.hi, "index {c} outside the plane {}..{}", self.lo, self.hi);
        // SAFETY: as in `get`.
        unsafe { *self.ptrs[a].0.add(c) = v }
    }
}

/// One of the six sides of the domain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    XLo,
    XHi,
    YLo,
    YHi,
    ZLo,
    ZHi,
}

impl Side {
    pub const ALL: [Side; 6] = [Side::XLo, Side::XHi, Side::YLo, Side::YHi, Side::ZLo, Side::ZHi];

    /// Normal direction, 0..3.
    pub fn dir(self) -> usize {
        self as usize / 2
    }

    /// True for the high side (x = Lx).
    pub fn is_hi(self) -> bool {
        self as usize % 2 == 1
    }

    /// Position 0..6.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Outward normal sign: -1 on a low side, +1 on a high side.
    pub fn outward(self) -> f64 {
        if self.is_hi() {
            1.0
        } else {
            -1.0
        }
    }

    /// Name as in case files (`x_lo`, ...).
    pub fn name(self) -> &'static str {
        ["x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi"][self as usize]
    }
}

/// A wall condition for the velocity (the pressure and species have zero
/// normal gradient at every wall).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wall {
    /// Zero velocity at the wall.
    NoSlip,
    /// Zero normal velocity and zero tangential stress.
    FreeSlip,
}

/// What a boundary patch imposes.
#[derive(Debug, Clone, PartialEq)]
pub enum PatchKind {
    /// Uniform normal inflow velocity (m/s, into the domain) with the species
    /// mass fractions of the incoming gas (one per species, in species order).
    /// Zero tangential velocity. The species values are also imposed by
    /// diffusion (a Dirichlet face); with velocity 0 the patch is a
    /// fixed-composition wall.
    Inflow {
        velocity: f64,
        species: Vec<f64>,
        /// `velocity` is superficial (volume flow per area, m/s): the face
        /// velocity is `velocity / eps` of the adjacent cell, so the inflow
        /// stays fixed however dense the bed next to the inlet is.
        superficial: bool,
    },
    /// Prescribed pressure (Pa); zero normal gradient of the velocity and of
    /// the species.
    Outflow { pressure: f64 },
}

/// A rectangle on a side: `lo..hi` (m) in the side's two tangential
/// directions, in increasing direction order (for `x_lo`: y then z).
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    pub name: String,
    pub side: Side,
    pub lo: [f64; 2],
    pub hi: [f64; 2],
    pub kind: PatchKind,
}

/// The condition on one boundary face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceBc {
    Wall(Wall),
    /// Index into [`Boundaries::patches`].
    Inflow(usize),
    /// Index into [`Boundaries::patches`].
    Outflow(usize),
    Periodic,
}

/// The default condition of a side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SideBc {
    Wall(Wall),
    Periodic,
}

/// The boundary set-up of a grid.
#[derive(Debug, Clone)]
pub struct Boundaries {
    pub sides: [SideBc; 6],
    pub patches: Vec<Patch>,
    /// Per side, the condition of each boundary face, indexed by
    /// `a + n_a * b` over the side's tangential cell indices `(a, b)`.
    face_bc: [Vec<FaceBc>; 6],
    /// Per direction: periodic.
    pub periodic: [bool; 3],
}

/// Why a boundary set-up cannot be right.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryError {
    /// Which item: a side name or a patch name.
    pub item: String,
    pub message: String,
}

impl Boundaries {
    /// Resolve patches to faces, refusing set-ups that cannot be right:
    /// a periodic side opposite a non-periodic one, a patch on a periodic side,
    /// a patch outside its side or covering no face, two overlapping patches,
    /// an inflow with nonzero velocity in a domain without an outflow.
    pub fn new(grid: &Grid, sides: [SideBc; 6], patches: Vec<Patch>) -> Result<Boundaries, BoundaryError> {
        let mut periodic = [false; 3];
        for d in 0..3 {
            let lo = sides[2 * d] == SideBc::Periodic;
            let hi = sides[2 * d + 1] == SideBc::Periodic;
            if lo != hi {
                return Err(BoundaryError {
                    item: Side::ALL[2 * d].name().into(),
                    message: format!(
                        "{} and {} must both be periodic or neither",
                        Side::ALL[2 * d].name(),
                        Side::ALL[2 * d + 1].name()
                    ),
                });
            }
            periodic[d] = lo;
        }
        let mut face_bc: [Vec<FaceBc>; 6] = Default::default();
        for s in Side::ALL {
            let (a, b) = others(s.dir());
            let def = match sides[s.index()] {
                SideBc::Wall(w) => FaceBc::Wall(w),
                SideBc::Periodic => FaceBc::Periodic,
            };
            face_bc[s.index()] = vec![def; grid.n[a] * grid.n[b]];
        }
        let ext = grid.extent();
        let tol = 1e-9 * ext.iter().cloned().fold(0.0, f64::max);
        for (pi, p) in patches.iter().enumerate() {
            let err = |m: String| BoundaryError {
                item: p.name.clone(),
                message: m,
            };
            let d = p.side.dir();
            if periodic[d] {
                return Err(err(format!("side {} is periodic and cannot hold a patch", p.side.name())));
            }
            let (a, b) = others(d);
            for (t, dir) in [(0, a), (1, b)] {
                let lo_ok = p.lo[t] >= grid.origin[dir] - tol;
                let hi_ok = p.hi[t] <= grid.origin[dir] + ext[dir] + tol;
                let ordered = p.lo[t] < p.hi[t];
                if !ordered || !lo_ok || !hi_ok {
                    return Err(err(format!(
                        "rectangle {:?}..{:?} lies outside side {} (its extent is {:?}..{:?} m)",
                        p.lo,
                        p.hi,
                        p.side.name(),
                        [grid.origin[a], grid.origin[b]],
                        [grid.origin[a] + ext[a], grid.origin[b] + ext[b]]
                    )));
                }
            }
            let kind = match p.kind {
                PatchKind::Inflow { .. } => FaceBc::Inflow(pi),
                PatchKind::Outflow { .. } => FaceBc::Outflow(pi),
            };
            let mut covered = 0;
            for q in 0..grid.n[b] {
                for r in 0..grid.n[a] {
                    let ca = grid.origin[a] + (r as f64 + 0.5) * grid.h[a];
                    let cb = grid.origin[b] + (q as f64 + 0.5) * grid.h[b];
                    if ca > p.lo[0] && ca < p.hi[0] && cb > p.lo[1] && cb < p.hi[1] {
                        let slot = &mut face_bc[p.side.index()][r + grid.n[a] * q];
                        if let FaceBc::Inflow(o) | FaceBc::Outflow(o) = *slot {
                            return Err(err(format!("overlaps patch `{}`", patches[o].name)));
                        }
                        *slot = kind;
                        covered += 1;
                    }
                }
            }
            if covered == 0 {
                return Err(err("covers no boundary face (smaller than a cell?)".into()));
            }
        }
        let has_out = patches.iter().any(|p| matches!(p.kind, PatchKind::Outflow { .. }));
        if !has_out {
            if let Some(p) = patches
                .iter()
                .find(|p| matches!(p.kind, PatchKind::Inflow { velocity, .. } if velocity != 0.0))
            {
                return Err(BoundaryError {
                    item: p.name.clone(),
                    message: "an inflow into a closed domain: add an outflow patch".into(),
                });
            }
        }
        Ok(Boundaries {
            sides,
            patches,
            face_bc,
            periodic,
        })
    }

    /// The condition of the boundary face of side `s` at tangential cell `(a, b)`.
    #[inline]
    pub fn face_bc(&self, grid: &Grid, s: Side, a: usize, b: usize) -> FaceBc {
        let (da, _) = others(s.dir());
        self.face_bc[s.index()][a + grid.n[da] * b]
    }

    /// True if some face is an outflow (the pressure level is fixed).
    pub fn has_outflow(&self) -> bool {
        self.patches.iter().any(|p| matches!(p.kind, PatchKind::Outflow { .. }))
    }

    /// Visit every boundary face of the non-periodic sides:
    /// `f(side, face index, adjacent interior cell index, condition)`.
    pub fn for_each_boundary_face(&self, grid: &Grid, mut f: impl FnMut(Side, usize, usize, FaceBc)) {
        for s in Side::ALL {
            let d = s.dir();
            if self.periodic[d] {
                continue;
            }
            let (a, b) = others(d);
            for q in 0..grid.n[b] {
                for r in 0..grid.n[a] {
                    let mut c = [0isize; 3];
                    c[a] = r as isize;
                    c[b] = q as isize;
                    c[d] = if s.is_hi() { grid.n[d] as isize - 1 } else { 0 };
                    let cell = grid.idx(c[0], c[1], c[2]);
                    let face = if s.is_hi() { cell + grid.stride(d) } else { cell };
                    f(s, face, cell, self.face_bc[s.index()][r + grid.n[a] * q]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn riser() -> Grid {
        Grid::new([28, 5, 628], [0.07, 0.0125, 1.57], [0.0; 3])
    }

    #[test]
    fn index_roundtrip_and_strides() {
        let g = Grid::new([3, 4, 5], [1.0; 3], [0.0; 3]);
        for (i, j, k) in [(0, 0, 0), (-2, -2, -2), (5, 6, 7), (2, 3, 4)] {
            let c = g.idx(i, j, k);
            assert_eq!(g.ijk(c), [i, j, k]);
            assert_eq!(g.idx(i + 1, j, k), c + g.stride(0));
            assert_eq!(g.idx(i, j + 1, k), c + g.stride(1));
            assert_eq!(g.idx(i, j, k + 1), c + g.stride(2));
        }
        assert_eq!(g.face_centre(0, 0, 0, 0), [0.0, 1.0 / 8.0, 0.1]);
    }

    #[test]
    fn periodic_and_mirror_ghosts() {
        let g = Grid::new([4, 3, 2], [1.0; 3], [0.0; 3]);
        let mut x = g.field();
        g.for_each_cell(|i, j, k, c| x[c] = (i + 10 * j + 100 * k) as f64);
        g.fill_ghosts_mirror(&mut x, [true, false, false]);
        assert_eq!(x[g.idx(-1, 0, 0)], x[g.idx(3, 0, 0)]);
        assert_eq!(x[g.idx(4, 1, 1)], x[g.idx(0, 1, 1)]);
        assert_eq!(x[g.idx(1, -1, 0)], x[g.idx(1, 0, 0)]);
        assert_eq!(x[g.idx(1, -2, 0)], x[g.idx(1, 1, 0)]);
        assert_eq!(x[g.idx(-1, -1, 2)], x[g.idx(3, 0, 1)]);
    }

    #[test]
    fn riser_outlet_patch_and_refusals() {
        let g = riser();
        let walls = [SideBc::Wall(Wall::NoSlip); 6];
        let inlet = Patch {
            name: "inlet".into(),
            side: Side::ZLo,
            lo: [0.0, 0.0],
            hi: [0.07, 0.0125],
            kind: PatchKind::Inflow {
                velocity: 5.0,
                species: vec![],
                superficial: false,
            },
        };
        let outlet = Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, 1.5],
            hi: [0.0125, 1.57],
            kind: PatchKind::Outflow { pressure: 0.0 },
        };
        let b = Boundaries::new(&g, walls, vec![inlet.clone(), outlet.clone()]).unwrap();
        let mut n_out = 0;
        b.for_each_boundary_face(&g, |_, _, _, bc| n_out += matches!(bc, FaceBc::Outflow(_)) as usize);
        assert_eq!(n_out, 5 * 28);
        assert!(Boundaries::new(&g, walls, vec![inlet.clone()]).is_err());
        let mut far = outlet.clone();
        far.hi = [0.0125, 1.6];
        assert!(Boundaries::new(&g, walls, vec![inlet.clone(), far]).is_err());
        let mut twin = outlet.clone();
        twin.name = "twin".into();
        twin.lo = [0.0, 1.55];
        let e = Boundaries::new(&g, walls, vec![inlet, outlet, twin]).unwrap_err();
        assert!(e.message.contains("overlaps"));
    }
}
