//! Particle–grid weights: the regularised Dirac delta of Deen, van Sint
//! Annaland & Kuipers (2004) integrated exactly over control volumes, and the
//! particle-centroid method (MODEL.md section 5).
//!
//! ## The kernel
//! A tensor product of the 1D clipped polynomial of half-width `a` (m):
//! ```text
//! delta(x) = 15/(16 a) [ (x/a)^4 - 2 (x/a)^2 + 1 ]   for |x| <= a, else 0     (1/m)
//! P(s)     = (3/16) s^5 - (5/8) s^3 + (15/16) s,    P(+-1) = +-1/2
//! w        = P(s_hi) - P(s_lo),   s = clamp((x_bound - x_p) / a, -1, 1)
//! ```
//! A control volume gets the exact integral of the kernel over its extent, so
//! the weights of a particle sum to one by construction (the integrals
//! telescope: neighbouring volumes share the very same floating-point bound).
//!
//! ## Control volumes
//! - Cell quantities (voidage, pressure gradient, species): the cells.
//! - Velocity component `d`: its own staggered control volumes, the cells
//!   shifted by `h_d / 2` along `d` (unchanged across). Only interior faces
//!   carry gas unknowns (faces `1..n_d-1` on a non-periodic axis), so the two
//!   half volumes at the ends of the axis are merged into their neighbours:
//!   face 1 owns `[x0, x0 + 1.5 h]`, face `n-1` owns `[x1 - 1.5 h, x1]`.
//!   Deposition onto a face and interpolation from it use the same weights,
//!   which is what makes the exchange exactly conservative. An axis with a
//!   single cell has no velocity unknown along it: the weights are empty.
//!
//! ## Walls and open boundaries (choice, documented)
//! The part of the kernel that lies beyond a non-periodic side is mirrored
//! back inside (the image of `[x_p - a, x0]` is `[x0, 2 x0 - x_p + a]`). The
//! same treatment at walls, inflow and outflow patches: nothing is lost, so
//! deposited volume, momentum and species sink sum to the particle totals
//! also next to walls and in the outlet region. On periodic axes the kernel
//! wraps. Either needs `a <= L` (mirror) or `2 a <= L` (wrap), checked by
//! [`check_width`]; the support must also fit [`MAX_W`] volumes (`a <= 3 h`).
//!
//! ## Centroid method
//! Weight one on the (staggered) volume that holds the particle centre.
//!
//! ## Filling the table
//! The coupling fills a [`WeightTable`] [`LANES`] particles at a time
//! ([`RowsMut::set`]): the operations of one particle's sets, lane by lane,
//! with selects for their branches, so the same bits as a row at a time
//! ([`RowMut::set`]); rows on periodic axes and centroid rows go one at a
//! time (`examples/weights_batches.rs` compares the two).

use rayon::prelude::*;

/// The smallest kernel half-width a case may ask for, particle diameters
/// (`coupling.kernel_half_width`; stability/kernel_width measures it).
///
/// A cell's weight changes with the particle position at most at
/// `max |delta(lo - x_p) - delta(hi - x_p)|`, which is the kernel's peak
/// `15/(16 a)` when the kernel is narrower than the cell (`2 a <= h`). A sphere
/// of diameter `d` crossing a cell face changes its own volume fraction in
/// the cell at most at its largest cross-section over its volume,
/// `(pi d^2/4) / (pi d^3/6) = 3/(2 d)`. The kernel is sharper than the
/// particle itself, so the voidage spikes as particles cross cells, when
/// `15/(16 a) > 3/(2 d)`, i.e. `a < (15/24) d`. For cells narrower than the
/// kernel (`h < 2 a`, i.e. `h < 1.25 d` at the limit) the two kernel edges
/// overlap and the true limit is lower: the bound is then conservative.
pub const MIN_HALF_WIDTH_DIAMETERS: f64 = 15.0 / 24.0;

/// The largest rate of change, 1/m, of a cell's 1D weight with the particle
/// position: `max_x |delta(x) - delta(x - h)|` for a kernel of half-width
/// `a` (m) and cells of `h` (m); `15/(16 a)` when `2 a <= h`, otherwise
/// found on a fine scan (the kernel is a polynomial: smooth, and 20,000 points
/// resolve its maximum to 1e-8 relative).
pub fn max_weight_slope(a: f64, h: f64) -> f64 {
    if 2.0 * a <= h {
        return 15.0 / (16.0 * a);
    }
    let n = 20_000;
    (0..=n)
        .map(|k| {
            let x = -a + (2.0 * a + h) * k as f64 / n as f64;
            (delta(x, a) - delta(x - h, a)).abs()
        })
        .fold(0.0, f64::max)
}

/// The largest weight one cell receives from one particle along one axis
/// (the particle centred in the cell): `2 P(h / (2 a))`.
pub fn max_cell_weight(a: f64, h: f64) -> f64 {
    2.0 * p_int(h / (2.0 * a))
}

/// Largest number of control volumes along one axis that a particle touches.
pub const MAX_W: usize = 8;

/// The 1D weights of one particle along one axis: `len` volumes with axis
/// indices `idx` (wrapped into `0..n` on periodic axes) and weights `w`.
#[derive(Debug, Clone, Copy)]
pub struct Weights1 {
    pub len: usize,
    pub idx: [u32; MAX_W],
    pub w: [f64; MAX_W],
}

impl Default for Weights1 {
    fn default() -> Self {
        Self {
            len: 0,
            idx: [0; MAX_W],
            w: [0.0; MAX_W],
        }
    }
}

/// Equal when the used entries are (the rest are stale scratch).
impl PartialEq for Weights1 {
    fn eq(&self, o: &Self) -> bool {
        self.len == o.len && self.idx[..self.len] == o.idx[..o.len] && self.w[..self.len] == o.w[..o.len]
    }
}

impl Weights1 {
    /// Sum of the weights (1 up to round-off, 0 for an axis without unknowns).
    pub fn sum(&self) -> f64 {
        self.w[..self.len].iter().sum()
    }
}

/// One axis of the grid: low corner `x0` (m), spacing `h` (m), `n` cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub x0: f64,
    pub h: f64,
    pub n: usize,
    pub periodic: bool,
}

impl Axis {
    /// Domain length, m.
    pub fn length(&self) -> f64 {
        self.h * self.n as f64
    }
    /// Coordinate of cell boundary `i` (`x0 + i h`), m; the one expression
    /// every weight uses, so that shared bounds are bit-identical.
    #[inline]
    fn bound(&self, i: f64) -> f64 {
        self.x0 + i * self.h
    }
    /// The position brought into the domain: wrapped on a periodic axis,
    /// clamped otherwise (a particle centre outside the domain deposits at
    /// the boundary).
    #[inline]
    pub fn inside(&self, x: f64) -> f64 {
        let l = self.length();
        if self.periodic {
            let r = (x - self.x0).rem_euclid(l);
            self.x0 + r
        } else {
            x.clamp(self.x0, self.x0 + l)
        }
    }
}

/// How particles are mapped to the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// The exact-integral polynomial kernel; half-width in particle diameters.
    Kernel { half_width_diameters: f64 },
    /// Weight one on the volume holding the centre.
    Centroid,
}

/// `P(s)`, the integral of the unit kernel from 0 to `s` (clamped to [-1, 1]).
#[inline]
pub fn p_int(s: f64) -> f64 {
    let s = s.clamp(-1.0, 1.0);
    let s2 = s * s;
    s * (15.0 / 16.0 + s2 * (-5.0 / 8.0 + s2 * 3.0 / 16.0))
}

/// The kernel value `delta(x)` of half-width `a`, 1/m.
#[inline]
pub fn delta(x: f64, a: f64) -> f64 {
    let s = x / a;
    if s.abs() > 1.0 {
        0.0
    } else {
        15.0 / (16.0 * a) * (s * s * s * s - 2.0 * s * s + 1.0)
    }
}

/// The most volumes of spacing `h` (m) that a kernel of half-width `a` (m)
/// touches along one axis (cells or staggered volumes): `floor(2 a / h) + 2`.
#[inline]
pub fn max_span(a: f64, h: f64) -> usize {
    (2.0 * a / h).floor() as usize + 2
}

/// Check that a kernel of half-width `a` (m) fits the axis: `Err` says why.
pub fn check_width(ax: &Axis, a: f64) -> Result<(), String> {
    let l = ax.length();
    if ax.periodic && 2.0 * a > l {
        return Err(format!(
            "the kernel (width 2a = {:e} m) is wider than the periodic domain ({l:e} m)",
            2.0 * a
        ));
    }
    if !ax.periodic && a > l {
        return Err(format!(
            "the kernel half-width {a:e} m exceeds the domain length {l:e} m (its mirror image would leave the domain)"
        ));
    }
    let count = max_span(a, ax.h);
    if count > MAX_W {
        return Err(format!(
            "the kernel spans up to {count} cells of {:e} m; at most {MAX_W} are supported (half-width <= 3 cells)",
            ax.h
        ));
    }
    Ok(())
}

/// Whether `f64::floor` is one instruction on the build's CPU (SSE4.1's
/// `roundsd`/`roundpd`, or any non-x86 target); without it, it is a libm
/// call, and [`floor_i`] and [`floor_f`] correct a truncation by hand.
const HW_FLOOR: bool = cfg!(any(
    target_feature = "sse4.1",
    not(any(target_arch = "x86", target_arch = "x86_64"))
));

/// `floor(v)` as an integer, for finite `|v| < 2^63`. Where the build's
/// CPU has SSE4.1 (`.cargo/config.toml` builds for the compiling CPU)
/// `f64::floor` is one `roundsd`; without it, it is a libm call, which cost
/// a tenth of the weights on the baseline x86-64, so the truncation is
/// corrected by hand there. Both are exact: the same integer.
#[inline]
fn floor_i(v: f64) -> isize {
    if HW_FLOOR {
        return v.floor() as isize;
    }
    let t = v as isize;
    if (t as f64) > v {
        t - 1
    } else {
        t
    }
}

/// The kernel's integrals over the `w.len()` consecutive volumes of a slot,
/// volume `q` spanning `[bound(q), bound(q + 1)]`, into `w`, with the mirror images at
/// both ends of a non-periodic axis (`[lo, hi]` mirrored at `x0` is
/// `[2 x0 - hi, 2 x0 - lo]`). On a periodic axis the volumes are visited
/// unwrapped (their indices wrapped afterwards), so every piece of the
/// kernel is counted once, without images.
///
/// Each bound's `P` is evaluated once and shared by its two volumes, and
/// the images are added only where the kernel reaches past an end: an image
/// beyond the kernel's support is `P(-1) - P(-1) = 0` exactly, so the
/// weights are bit-identical to adding both images to every volume.
///
/// The work is done for all `w.len()` volumes of the slot (its capacity,
/// fixed per grid axis, so the dispatch below always takes the same arm),
/// `w.len() + 1` bounds as one fixed-size array: the compiler evaluates
/// `P` on them as vector lanes, the same operations lane by lane, so the
/// same bits as one bound at a time. The caller keeps the first `m` (its
/// set's count); the entries past them are scratch that no reader looks
/// at.
#[inline(always)]
fn integrate_volumes(ax: &Axis, xp: f64, k: Half, bound: impl Fn(usize) -> f64, w: &mut [f64]) {
    match w.len() {
        0 => {}
        1 => integrate_fixed::<2>(ax, xp, k, bound, w),
        2 => integrate_fixed::<3>(ax, xp, k, bound, w),
        3 => integrate_fixed::<4>(ax, xp, k, bound, w),
        4 => integrate_fixed::<5>(ax, xp, k, bound, w),
        5 => integrate_fixed::<6>(ax, xp, k, bound, w),
        6 => integrate_fixed::<7>(ax, xp, k, bound, w),
        7 => integrate_fixed::<8>(ax, xp, k, bound, w),
        _ => integrate_fixed::<{ MAX_W + 1 }>(ax, xp, k, bound, &mut w[..MAX_W]),
    }
}

/// [`integrate_volumes`] over `B - 1` volumes (`B` bounds).
#[inline(always)]
fn integrate_fixed<const B: usize>(ax: &Axis, xp: f64, k: Half, bound: impl Fn(usize) -> f64, w: &mut [f64]) {
    // Scaled by 1/a (one division per particle, not one per bound: a tenth
    // of the weights' time); the shared bounds still give shared values.
    let Half { a, inv_a } = k;
    let w = &mut w[..B - 1];
    let b: [f64; B] = std::array::from_fn(&bound);
    let p: [f64; B] = std::array::from_fn(|q| p_int((b[q] - xp) * inv_a));
    for (q, wq) in w.iter_mut().enumerate() {
        *wq = p[q + 1] - p[q];
    }
    if ax.periodic {
        return;
    }
    // A margin far above the round-off of the image bounds (1e-13 of a).
    let reach = a * (1.0 + 1e-9);
    let x0 = ax.x0;
    let x1 = ax.x0 + ax.length();
    // The image at an end the kernel does not reach is `P(-1) - P(-1) = +0`
    // in every volume, and adding +0 leaves a weight as it is: each end's
    // images are added only where the kernel reaches it. The image of a
    // volume `[lo, hi]` at `x0` is `[2 x0 - hi, 2 x0 - lo]`, so its integral
    // is `P(2 x0 - lo) - P(2 x0 - hi)` (arguments scaled as below), and the
    // value at each bound is shared by its two volumes, as above.
    let near = [xp - x0 <= reach, x1 - xp <= reach];
    for (side, end) in [(0, x0), (1, x1)] {
        if !near[side] {
            continue;
        }
        let pi: [f64; B] = std::array::from_fn(|q| p_int(((2.0 * end - b[q]) - xp) * inv_a));
        for (q, wq) in w.iter_mut().enumerate() {
            *wq += pi[q] - pi[q + 1];
        }
    }
}

/// A kernel half-width `a` (m) with its reciprocal `1 / a` (1/m), formed
/// once per particle: the six sets of a particle share it (a division per
/// set cost more than the rest of a set's set-up).
#[derive(Debug, Clone, Copy)]
struct Half {
    a: f64,
    inv_a: f64,
}

impl Half {
    #[inline(always)]
    fn new(a: Option<f64>) -> Option<Half> {
        a.map(|a| Half { a, inv_a: 1.0 / a })
    }
}

/// The axis indices of `m` consecutive volumes from `lo` into `out` (wrapped
/// into `0..n` on a periodic axis), and its length.
#[inline]
fn set_indices(out: &mut Weights1, ax: &Axis, lo: isize, m: usize) {
    let n = ax.n as isize;
    let idx = &mut out.idx[..m];
    if ax.periodic {
        for (q, i) in idx.iter_mut().enumerate() {
            *i = (lo + q as isize).rem_euclid(n) as u32;
        }
    } else {
        for (q, i) in idx.iter_mut().enumerate() {
            *i = (lo + q as isize) as u32;
        }
    }
    out.len = m;
}

/// Weights of a particle at `x` (m) over the cells of an axis. `a` is the
/// kernel half-width (m); `None` is the centroid method.
pub fn cell_weights(ax: &Axis, x: f64, a: Option<f64>) -> Weights1 {
    let mut out = Weights1::default();
    set_cell_weights(&mut out, ax, x, a);
    out
}

/// [`cell_weights`] into `out`, in place.
#[inline]
pub fn set_cell_weights(out: &mut Weights1, ax: &Axis, x: f64, a: Option<f64>) {
    let (lo, m) = cell_set(ax, 1.0 / ax.h, x, Half::new(a), &mut out.w);
    set_indices(out, ax, lo, m);
}

/// The cell weights of a particle at `x` into `w[..m]`: returns the first
/// cell's axis index (not wrapped) and `m`. `inv_h` is `1 / ax.h`.
#[inline(always)]
fn cell_set(ax: &Axis, inv_h: f64, x: f64, k: Option<Half>, w: &mut [f64]) -> (isize, usize) {
    let n = ax.n as isize;
    let xp = ax.inside(x);
    let Some(k) = k else {
        w[0] = 1.0;
        return (floor_i((xp - ax.x0) / ax.h).clamp(0, n - 1), 1);
    };
    let a = k.a;
    let mut lo = floor_i((xp - a - ax.x0) * inv_h);
    let mut hi = floor_i((xp + a - ax.x0) * inv_h);
    if !ax.periodic {
        lo = lo.max(0);
        hi = hi.min(n - 1);
    }
    let m = (hi - lo + 1) as usize;
    assert!(m <= w.len(), "a kernel over {m} volumes, room for {}", w.len());
    integrate_volumes(ax, xp, k, |q| ax.bound((lo + q as isize) as f64), w);
    (lo, m)
}

/// Weights of a particle at `x` (m) over the staggered control volumes of
/// the velocity component along this axis (face indices; see the module
/// docs for the merged end volumes). Empty on a non-periodic single-cell axis.
pub fn face_weights(ax: &Axis, x: f64, a: Option<f64>) -> Weights1 {
    let mut out = Weights1::default();
    set_face_weights(&mut out, ax, x, a);
    out
}

/// [`face_weights`] into `out`, in place.
#[inline]
pub fn set_face_weights(out: &mut Weights1, ax: &Axis, x: f64, a: Option<f64>) {
    let (lo, m) = face_set(ax, 1.0 / ax.h, x, Half::new(a), &mut out.w);
    set_indices(out, ax, lo, m);
}

/// The staggered-volume weights of a particle at `x` into `w[..m]`:
/// returns the first face's axis index (not wrapped) and `m` (0 on a
/// non-periodic single-cell axis). `inv_h` is `1 / ax.h`.
#[inline(always)]
fn face_set(ax: &Axis, inv_h: f64, x: f64, k: Option<Half>, w: &mut [f64]) -> (isize, usize) {
    let n = ax.n as isize;
    if !ax.periodic && n < 2 {
        return (0, 0);
    }
    let xp = ax.inside(x);
    // Face i owns [x0 + (i - 1/2) h, x0 + (i + 1/2) h]; on a non-periodic
    // axis face 1 starts at x0 and face n-1 ends at x1.
    let (first, last) = if ax.periodic { (isize::MIN, isize::MAX) } else { (1, n - 1) };
    let Some(k) = k else {
        let i = floor_i((xp - ax.x0) / ax.h + 0.5);
        w[0] = 1.0;
        return (if ax.periodic { i } else { i.clamp(first, last) }, 1);
    };
    let a = k.a;
    let mut lo = floor_i((xp - a - ax.x0) * inv_h + 0.5);
    let mut hi = floor_i((xp + a - ax.x0) * inv_h + 0.5);
    if !ax.periodic {
        // Both ends clamped: a support inside the merged end volume still
        // lands on face 1 (or n-1).
        lo = lo.clamp(first, last);
        hi = hi.clamp(first, last);
    }
    let m = (hi - lo + 1) as usize;
    assert!(m <= w.len(), "a kernel over {m} volumes, room for {}", w.len());
    // Volume q spans [bound(q), bound(q + 1)]; neighbours share the
    // bound x0 + (i + 1/2) h (i + 1/2 is exact in f64).
    let bound = |q: usize| {
        if q == 0 {
            if lo == first {
                ax.x0
            } else {
                ax.bound(lo as f64 - 0.5)
            }
        } else {
            let i = lo + q as isize - 1;
            if i == last {
                ax.bound(n as f64)
            } else {
                ax.bound(i as f64 + 0.5)
            }
        }
    };
    integrate_volumes(ax, xp, k, bound, w);
    (lo, m)
}

/// The weights of one particle: per axis over cells, and per axis over that
/// axis's velocity control volumes. Velocity component `d` uses `face[d]`
/// along `d` and `cell[e]` along the other axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ParticleWeights {
    pub cell: [Weights1; 3],
    pub face: [Weights1; 3],
}

impl ParticleWeights {
    /// Weights of a particle at `x` (m) on the grid of `axes`.
    pub fn new(axes: &[Axis; 3], x: [f64; 3], a: Option<f64>) -> Self {
        let mut w = Self::default();
        w.set(axes, x, a);
        w
    }

    /// [`ParticleWeights::new`] in place (no 600-byte copy per particle).
    /// Entries past each `len` keep stale values and are never read.
    #[inline]
    pub fn set(&mut self, axes: &[Axis; 3], x: [f64; 3], a: Option<f64>) {
        for d in 0..3 {
            set_cell_weights(&mut self.cell[d], &axes[d], x[d], a);
            set_face_weights(&mut self.face[d], &axes[d], x[d], a);
        }
    }

    /// The three axis weights of velocity component `d` (or of cells with `None`).
    #[inline]
    pub fn axes(&self, comp: Option<usize>) -> [&Weights1; 3] {
        std::array::from_fn(|e| if comp == Some(e) { &self.face[e] } else { &self.cell[e] })
    }
}

/// One axis's weights of one particle, as [`for_each_weight`] reads them:
/// [`Weights1`] or a row of the packed [`WeightTable`].
pub trait AxisWeights {
    /// Number of volumes.
    fn count(&self) -> usize;
    /// Axis index of volume `q` (wrapped on a periodic axis).
    fn index(&self, q: usize) -> u32;
    /// Weight of volume `q`.
    fn weight(&self, q: usize) -> f64;
}

impl AxisWeights for &Weights1 {
    #[inline(always)]
    fn count(&self) -> usize {
        self.len
    }
    #[inline(always)]
    fn index(&self, q: usize) -> u32 {
        self.idx[q]
    }
    #[inline(always)]
    fn weight(&self, q: usize) -> f64 {
        self.w[q]
    }
}

/// Visit the tensor-product weights `(i, j, k, w)` of one field kind
/// (always inlined: as a call, with the closure called per weight, it was a
/// fifth of the coupling's time).
#[inline(always)]
pub fn for_each_weight<A: AxisWeights>(ws: [A; 3], mut f: impl FnMut(isize, isize, isize, f64)) {
    let [wx, wy, wz] = ws;
    for c in 0..wz.count() {
        let (kc, wc) = (wz.index(c) as isize, wz.weight(c));
        for b in 0..wy.count() {
            let (jb, wyz) = (wy.index(b) as isize, wy.weight(b) * wc);
            for a in 0..wx.count() {
                f(wx.index(a) as isize, jb, kc, wx.weight(a) * wyz);
            }
        }
    }
}

/// A visitor of one particle's weights as x-runs ([`visit_runs`]): the
/// volumes of one (y, z) row of the stencil are consecutive in the flat,
/// x-fastest layout unless the row wraps around a periodic x-axis.
///
/// The runs of a straight stencil (no wrap) are checked once per visit:
/// [`RunVisitor::covers`] is asserted for the flat range of all its runs,
/// then each run goes to [`RunVisitor::run_unchecked`] (a bounds or window
/// test per run and array was 5 % of the coupling's instructions).
pub trait RunVisitor {
    /// Whether the visitor may touch every flat index in `lo..hi`.
    fn covers(&self, lo: usize, hi: usize) -> bool;
    /// `N` consecutive volumes from flat index `start`: volume `start + a`
    /// has the weight `wx[a] * wyz`, which the visitor forms in that order
    /// (the product [`for_each_weight`] passes on).
    ///
    /// # Safety
    /// `start..start + N` lies in a range that [`RunVisitor::covers`]
    /// accepted.
    unsafe fn run_unchecked<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64);
    /// [`RunVisitor::run_unchecked`], checked.
    #[inline(always)]
    fn run<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64) {
        assert!(
            self.covers(start, start + N),
            "run {start}..{} outside the visitor's range (a scatter's slab window, a gather's fields)",
            start + N
        );
        // SAFETY: checked on the line above.
        unsafe { self.run_unchecked::<N>(start, wx, wyz) }
    }
    /// One volume, flat index `idx`, weight `w` (the general path).
    fn one(&mut self, idx: usize, w: f64);
}

/// Visit the weights of one field kind of a row (`comp` as [`Row::axes`])
/// on the flat layout of `g`, in the order of [`for_each_weight`] (z, then
/// y, then x), with the same weight products: a gather or scatter written
/// as a [`RunVisitor`] keeps every bit of one written with
/// [`for_each_weight`].
///
/// Runs of 1 to 4 volumes go to [`RunVisitor::run_unchecked`] after one
/// [`RunVisitor::covers`] test of the whole stencil (to the checked
/// [`RunVisitor::run`] where a set wraps along y or z), unrolled at compile
/// time with one flat index per run; longer or wrapping runs go volume by
/// volume to [`RunVisitor::one`]. (Choice: the riser's kernels span 2 to 4
/// volumes per axis, where the loop and index work of a volume-by-volume
/// visit cost more than the arithmetic, callgrind.)
#[inline(always)]
pub fn visit_runs<V: RunVisitor>(row: &Row, comp: Option<usize>, g: &crate::grid::Grid, v: &mut V) {
    let [wx, wy, wz] = row.axes(comp);
    let n = wx.w.len();
    // A set that does not wrap is consecutive along its axis (`wrap` is
    // u32::MAX on a non-periodic axis: never reached).
    let straight = |s: &Packed1| !row.periodic || s.lo as u64 + s.w.len() as u64 <= s.wrap as u64;
    let yz = straight(&wy) && straight(&wz);
    match (straight(&wx), n) {
        (true, 1) => runs::<1, V>(wx, wy, wz, yz, g, v),
        (true, 2) => runs::<2, V>(wx, wy, wz, yz, g, v),
        (true, 3) => runs::<3, V>(wx, wy, wz, yz, g, v),
        (true, 4) => runs::<4, V>(wx, wy, wz, yz, g, v),
        _ => for_each_weight([wx, wy, wz], |a, b, c, w| v.one(g.idx(a, b, c), w)),
    }
}

/// The runs of [`visit_runs`]; with `straight` (no wrap along y and z) the
/// run starts advance by the grid's strides.
#[inline(always)]
fn runs<const N: usize, V: RunVisitor>(wx: Packed1, wy: Packed1, wz: Packed1, straight: bool, g: &crate::grid::Grid, v: &mut V) {
    let x: &[f64; N] = wx.w.try_into().expect("run length checked by visit_runs");
    let i0 = wx.lo as isize;
    if straight {
        let (sy, sz) = (g.stride(1), g.stride(2));
        // The counts bounded by MAX_W: told nothing, LLVM vectorised these
        // two- to four-trip loops, with run-time alias checks on every visit
        // that cost more than the loops.
        let (ny, nz) = (wy.w.len().min(MAX_W), wz.w.len().min(MAX_W));
        if ny == 0 || nz == 0 {
            return;
        }
        let mut plane = g.idx(i0, wy.lo as isize, wz.lo as isize);
        let end = plane + (nz - 1) * sz + (ny - 1) * sy + N;
        assert!(
            v.covers(plane, end),
            "stencil {plane}..{end} outside the visitor's range (a scatter's slab window, a gather's fields)"
        );
        for &wc in &wz.w[..nz] {
            let mut start = plane;
            for &wb in &wy.w[..ny] {
                // SAFETY: every run starts at `plane + c sz + b sy` with
                // `c < nz`, `b < ny`, and ends by `end`: inside the range
                // asserted above.
                unsafe { v.run_unchecked::<N>(start, x, wb * wc) };
                start += sy;
            }
            plane += sz;
        }
        return;
    }
    for c in 0..wz.count() {
        let (kc, wc) = (wz.index(c) as isize, wz.weight(c));
        for b in 0..wy.count() {
            let (jb, wyz) = (wy.index(b) as isize, wy.weight(b) * wc);
            v.run::<N>(g.idx(i0, jb, kc), x, wyz);
        }
    }
}

/// Interpolation of `F` fields at a particle: `s[f] = sum w field_f`, each
/// sum in the order of [`for_each_weight`].
pub struct Gather<'a, const F: usize> {
    pub fields: [&'a [f64]; F],
    pub s: [f64; F],
}

impl<'a, const F: usize> Gather<'a, F> {
    #[inline(always)]
    pub fn new(fields: [&'a [f64]; F]) -> Self {
        Self { fields, s: [0.0; F] }
    }
}

impl<const F: usize> RunVisitor for Gather<'_, F> {
    #[inline(always)]
    fn covers(&self, lo: usize, hi: usize) -> bool {
        lo <= hi && self.fields.iter().all(|f| hi <= f.len())
    }
    #[inline(always)]
    unsafe fn run_unchecked<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64) {
        let w: [f64; N] = std::array::from_fn(|a| wx[a] * wyz);
        // SAFETY: the caller's contract, `covers`.
        unsafe { self.add_run(start, &w) }
    }
    #[inline(always)]
    fn one(&mut self, idx: usize, w: f64) {
        for (s, field) in self.s.iter_mut().zip(self.fields) {
            *s += w * field[idx];
        }
    }
}

impl<const F: usize> Gather<'_, F> {
    /// `s[f] += w[a] field_f[start + a]` for `a < N`, in that order.
    ///
    /// # Safety
    /// `start + N <= field.len()` for every field.
    #[inline(always)]
    unsafe fn add_run<const N: usize>(&mut self, start: usize, w: &[f64; N]) {
        for (s, field) in self.s.iter_mut().zip(self.fields) {
            // SAFETY: the caller's contract.
            let v: &[f64; N] = unsafe { &*(field.as_ptr().add(start) as *const [f64; N]) };
            for a in 0..N {
                *s += w[a] * v[a];
            }
        }
    }
}

/// [`Gather`] of four fields stored interleaved (`packed[c] = [f0, f1, f2,
/// f3]` per volume, one 32-byte load) and `F` separate ones: the same
/// sums, in the same order, as a [`Gather`] of the eight fields apart.
pub struct PackedGather<'a, const F: usize> {
    pub packed: &'a [[f64; 4]],
    /// The four packed sums.
    pub s4: [f64; 4],
    /// The separate fields and their sums.
    pub rest: Gather<'a, F>,
}

impl<'a, const F: usize> PackedGather<'a, F> {
    #[inline(always)]
    pub fn new(packed: &'a [[f64; 4]], fields: [&'a [f64]; F]) -> Self {
        Self {
            packed,
            s4: [0.0; 4],
            rest: Gather::new(fields),
        }
    }
}

impl<const F: usize> RunVisitor for PackedGather<'_, F> {
    #[inline(always)]
    fn covers(&self, lo: usize, hi: usize) -> bool {
        hi <= self.packed.len() && self.rest.covers(lo, hi)
    }
    #[inline(always)]
    unsafe fn run_unchecked<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64) {
        let w: [f64; N] = std::array::from_fn(|a| wx[a] * wyz);
        // SAFETY: `start + N <= packed.len()` (the caller's contract,
        // `covers`).
        let v4: &[[f64; 4]; N] = unsafe { &*(self.packed.as_ptr().add(start) as *const [[f64; 4]; N]) };
        for (wa, va) in w.iter().zip(v4) {
            for (s, v) in self.s4.iter_mut().zip(va) {
                *s += wa * v;
            }
        }
        // SAFETY: as above, for the separate fields.
        unsafe { self.rest.add_run(start, &w) }
    }
    #[inline(always)]
    fn one(&mut self, idx: usize, w: f64) {
        for (s, v) in self.s4.iter_mut().zip(&self.packed[idx]) {
            *s += w * v;
        }
        self.rest.one(idx, w);
    }
}

/// The weights of all particles, packed: per particle six sets (cells along
/// x, y, z, then each axis's velocity volumes), each its first axis index,
/// its count and its weights in one row of `stride` values.
///
/// A [`ParticleWeights`] takes 624 bytes whatever the kernel (room for
/// [`MAX_W`] volumes per set, indices stored); a riser row takes 192 (20
/// weights and a 32-byte head). The coupling reads the weights in two
/// passes per gas step (deposition, forces; the drag pass only for
/// particles without a fluid sample); with 50,000 particles the unpacked
/// form streams 31 MB through each. With the scatter
/// lanes and cheaper drag and Sherwood powers (the same commits) map and
/// forces took 0.93 times their time (`SIMULTANEOUS=1 benches/ab.sh
/// c09fab9`, median of three pairs).
#[derive(Debug, Clone, Default)]
pub struct WeightTable {
    /// Room per set, volumes, and where each set starts in a row.
    cap: [usize; 6],
    off: [usize; 6],
    stride: usize,
    /// Per axis: `n` on a periodic axis (indices wrap there), else `u32::MAX`.
    wrap: [u32; 3],
    /// Whether any axis is periodic (from `wrap`, once).
    periodic: bool,
    /// Per axis `1 / h` (1/m), the grid's, formed once.
    inv_h: [f64; 3],
    heads: Vec<Head>,
    w: Vec<f64>,
    /// Per row, what its weights were computed from ([`WeightTable::key`]);
    /// [`NO_KEY`] where they are not valid.
    keys: Vec<[u64; 4]>,
    /// Whether any row may hold a key other than [`NO_KEY`].
    keyed: bool,
}

/// The key of a row whose weights are not valid (a new row, a new layout):
/// its last word is a NaN pattern that no half-width key takes.
pub const NO_KEY: [u64; 4] = [u64::MAX; 4];

/// A table's row layout, borrowed: `off`, `cap`, `wrap`, `inv_h` and
/// `stride` of [`WeightTable`].
type Layout<'s> = (&'s [usize; 6], &'s [usize; 6], &'s [u32; 3], &'s [f64; 3], usize);

/// A row's head: the first (wrapped) axis index and the count of each set.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Head {
    lo: [u32; 6],
    len: [u8; 6],
}

/// One set of a row, read by [`for_each_weight`].
#[derive(Debug, Clone, Copy)]
pub struct Packed1<'a> {
    lo: u32,
    wrap: u32,
    w: &'a [f64],
}

impl AxisWeights for Packed1<'_> {
    #[inline(always)]
    fn count(&self) -> usize {
        self.w.len()
    }
    #[inline(always)]
    fn index(&self, q: usize) -> u32 {
        let i = self.lo + q as u32;
        if i >= self.wrap {
            i - self.wrap
        } else {
            i
        }
    }
    #[inline(always)]
    fn weight(&self, q: usize) -> f64 {
        self.w[q]
    }
}

/// One particle's row of the table.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// Whether any axis is periodic (sets may wrap).
    periodic: bool,
    head: &'a Head,
    w: &'a [f64],
    off: &'a [usize; 6],
    wrap: &'a [u32; 3],
}

impl<'a> Row<'a> {
    #[inline(always)]
    fn set(&self, s: usize) -> Packed1<'a> {
        let (o, l) = (self.off[s], self.head.len[s] as usize);
        debug_assert!(o + l <= self.w.len());
        Packed1 {
            lo: self.head.lo[s],
            wrap: self.wrap[s % 3],
            // SAFETY: a set's count never exceeds its room (`cell_set` and
            // `face_set` assert `m <= cap`, `reserve_width` only widens the
            // room, new heads count 0), and `off[s] + cap[s] <= stride`, the
            // row's length, by the layout of `reserve_width`. (The checked
            // slice was a bounds test per set and visit.)
            w: unsafe { self.w.get_unchecked(o..o + l) },
        }
    }
    /// The three axis sets of velocity component `d` (or of cells with
    /// `None`), as [`ParticleWeights::axes`]. Written out, not with
    /// `std::array::from_fn`: that stayed an out-of-line call building the
    /// three sets on the stack, 13 % of the coupling's instructions
    /// (callgrind, one call per gather or scatter of a particle).
    #[inline(always)]
    pub fn axes(&self, comp: Option<usize>) -> [Packed1<'a>; 3] {
        let s = |e: usize| if comp == Some(e) { 3 + e } else { e };
        [self.set(s(0)), self.set(s(1)), self.set(s(2))]
    }
}

/// One particle's row, to fill.
pub struct RowMut<'a> {
    head: &'a mut Head,
    w: &'a mut [f64],
    off: &'a [usize; 6],
    cap: &'a [usize; 6],
    wrap: &'a [u32; 3],
    inv_h: &'a [f64; 3],
}

impl RowMut<'_> {
    /// The weights of a particle at `x` (m), kernel half-width `a` (m;
    /// `None`: centroid), straight into the row; returns the smallest and
    /// largest z index its cells and z-velocity volumes touch (`None`
    /// without any). The weights are those of [`ParticleWeights::set`], bit
    /// for bit. `axes` are the table's ([`WeightTable::new`]).
    #[inline]
    pub fn set(&mut self, axes: &[Axis; 3], x: [f64; 3], a: Option<f64>) -> Option<(u32, u32)> {
        // The z span as a plain (min, max) pair, (u32::MAX, 0) while empty:
        // an `Option` updated per set branched on every set.
        let mut z = (u32::MAX, 0u32);
        debug_assert!((0..3).all(|d| self.inv_h[d] == 1.0 / axes[d].h), "the table's axes");
        let k = Half::new(a);
        // Two loops by set kind: one loop over the six sets with the kind
        // chosen inside ran more instructions (callgrind).
        for d in 0..3 {
            let r = cell_set(&axes[d], self.inv_h[d], x[d], k, self.slot(d));
            self.put(d, r, &mut z);
        }
        for d in 0..3 {
            let r = face_set(&axes[d], self.inv_h[d], x[d], k, self.slot(3 + d));
            self.put(3 + d, r, &mut z);
        }
        (z.0 <= z.1).then_some(z)
    }

    #[inline(always)]
    fn slot(&mut self, s: usize) -> &mut [f64] {
        &mut self.w[self.off[s]..self.off[s] + self.cap[s]]
    }

    /// The head of set `s` from its first (unwrapped) index and count, and
    /// the z span of the row.
    #[inline(always)]
    fn put(&mut self, s: usize, (lo, m): (isize, usize), z: &mut (u32, u32)) {
        let d = s % 3;
        let wrap = self.wrap[d];
        let lo = if wrap == u32::MAX {
            lo as u32
        } else {
            // The packed form wraps once: `lo + q - n` past the end.
            let l = lo.rem_euclid(wrap as isize) as u32;
            assert!(l as usize + m <= 2 * wrap as usize, "periodic kernel wider than the axis");
            l
        };
        self.head.lo[s] = lo;
        self.head.len[s] = m as u8;
        if d == 2 {
            let hi = lo.wrapping_add(m as u32).wrapping_sub(1);
            let span = if hi < wrap { (lo, hi) } else { (0, wrap - 1) };
            // An empty set leaves the span as it is (selects, not branches).
            let span = if m > 0 { span } else { (u32::MAX, 0) };
            z.0 = z.0.min(span.0);
            z.1 = z.1.max(span.1);
        }
    }
}

/// Particles per batch of [`RowsMut::set`]: the `f64` lanes of one AVX2
/// register. (Eight, one AVX-512 register, took 0.86 of the time of the
/// rows one at a time on an AVX-512 machine, four took 0.69.)
pub const LANES: usize = 4;

/// `floor(v)` as an `f64`, exactly [`floor_i`]'s integer: one `roundpd`
/// lane where the build's CPU has SSE4.1 (the truncation corrected by hand
/// without it, as in [`floor_i`]).
#[inline(always)]
fn floor_f(v: f64) -> f64 {
    if HW_FLOOR {
        return v.floor();
    }
    floor_i(v) as f64
}

/// One set kind of one axis (cells, or with `FACE` the axis's velocity
/// volumes) for [`LANES`] particles at once: the first volume's axis index
/// `lo`, the count `m` (both as `f64`, exact integers) and the weights
/// `w[q][l]` of volume `q` of particle `l` (all `B - 1` of the slot; the
/// caller keeps the first `m`). The operations of [`cell_set`] and
/// [`face_set`] on a walled axis with a kernel, lane by lane and in the
/// same order, with selects for their branches: the same bits
/// (`batched_rows_match_particle_weights` checks it).
#[inline(always)]
fn lanes_set<const B: usize, const FACE: bool>(
    ax: &Axis,
    inv_h: f64,
    x: &[f64; LANES],
    a: &[f64; LANES],
    inv_a: &[f64; LANES],
) -> ([f64; LANES], [f64; LANES], [[f64; LANES]; B]) {
    debug_assert!(!ax.periodic && (!FACE || ax.n >= 2));
    let len = ax.length();
    let (x0, h, n) = (ax.x0, ax.h, ax.n as f64);
    let x1 = ax.x0 + len;
    let mut xp = [0.0; LANES];
    let mut lo = [0.0; LANES];
    let mut m = [0.0; LANES];
    for l in 0..LANES {
        xp[l] = x[l].clamp(x0, x0 + len);
        if FACE {
            // Face `i` owns `[x0 + (i - 1/2) h, x0 + (i + 1/2) h]`; faces 1
            // and n-1 the merged end volumes; both ends clamped.
            lo[l] = floor_f((xp[l] - a[l] - x0) * inv_h + 0.5).clamp(1.0, n - 1.0);
            m[l] = floor_f((xp[l] + a[l] - x0) * inv_h + 0.5).clamp(1.0, n - 1.0) - lo[l] + 1.0;
        } else {
            lo[l] = floor_f((xp[l] - a[l] - x0) * inv_h).max(0.0);
            m[l] = floor_f((xp[l] + a[l] - x0) * inv_h).min(n - 1.0) - lo[l] + 1.0;
        }
    }
    let mut b = [[0.0; LANES]; B];
    for (q, bq) in b.iter_mut().enumerate() {
        for l in 0..LANES {
            bq[l] = if FACE {
                let i = lo[l] + q as f64 - 1.0;
                if q == 0 && lo[l] == 1.0 {
                    x0
                } else if i == n - 1.0 {
                    x0 + n * h
                } else {
                    x0 + (i + 0.5) * h
                }
            } else {
                x0 + (lo[l] + q as f64) * h
            };
        }
    }
    // Row by row (a row is one bound or volume across the lanes), so that
    // each statement is one vector operation across the lanes (indexed by
    // `q` and `l`, LLVM vectorised along `q` instead, with gathers).
    let mut p = [[0.0; LANES]; B];
    for (pq, bq) in p.iter_mut().zip(&b) {
        *pq = p_lanes(bq, &xp, inv_a);
    }
    let mut w = [[0.0; LANES]; B];
    for (wq, pq) in w.iter_mut().zip(p.windows(2)) {
        for l in 0..LANES {
            wq[l] = pq[1][l] - pq[0][l];
        }
    }
    // The images at each end where some lane's kernel reaches it (as in
    // `integrate_fixed`); a lane that does not reach it keeps its weight.
    for side in 0..2 {
        let end = if side == 0 { x0 } else { x1 };
        let mut near = [false; LANES];
        for l in 0..LANES {
            let reach = a[l] * (1.0 + 1e-9);
            near[l] = if side == 0 { xp[l] - x0 <= reach } else { x1 - xp[l] <= reach };
        }
        if !near.iter().any(|&v| v) {
            continue;
        }
        let mut pi = [[0.0; LANES]; B];
        for (pq, bq) in pi.iter_mut().zip(&b) {
            let image: [f64; LANES] = std::array::from_fn(|l| 2.0 * end - bq[l]);
            *pq = p_lanes(&image, &xp, inv_a);
        }
        for (wq, pq) in w.iter_mut().zip(pi.windows(2)) {
            for l in 0..LANES {
                let v = wq[l] + (pq[0][l] - pq[1][l]);
                wq[l] = if near[l] { v } else { wq[l] };
            }
        }
    }
    (lo, m, w)
}

/// `P((b - xp) / a)` of each lane (`inv_a` is `1 / a`), as one vector
/// operation per step across the lanes.
#[inline(always)]
fn p_lanes(b: &[f64; LANES], xp: &[f64; LANES], inv_a: &[f64; LANES]) -> [f64; LANES] {
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        out[l] = p_int((b[l] - xp[l]) * inv_a[l]);
    }
    out
}

/// [`LANES`] consecutive rows of a [`WeightTable`], to fill at once.
pub struct RowsMut<'a> {
    heads: &'a mut [Head],
    w: &'a mut [f64],
    stride: usize,
    off: &'a [usize; 6],
    cap: &'a [usize; 6],
    wrap: &'a [u32; 3],
    inv_h: &'a [f64; 3],
}

impl RowsMut<'_> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.heads.len()
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.heads.is_empty()
    }

    /// Row `l` alone.
    fn row(&mut self, l: usize) -> RowMut<'_> {
        RowMut {
            head: &mut self.heads[l],
            w: &mut self.w[l * self.stride..(l + 1) * self.stride],
            off: self.off,
            cap: self.cap,
            wrap: self.wrap,
            inv_h: self.inv_h,
        }
    }

    /// Each row `l` as [`RowMut::set`] for a particle at `x(l)` (m) with
    /// the kernel half-width `a(l)` (m; `None`: centroid), and `span(l, z)`
    /// with its z span. A full batch of kernel rows on walled axes (two
    /// cells or more each) goes through [`LANES`] vector lanes; the rest
    /// row by row. The same bits either way.
    #[inline]
    pub fn set(
        &mut self,
        axes: &[Axis; 3],
        x: impl Fn(usize) -> [f64; 3],
        a: impl Fn(usize) -> Option<f64>,
        mut span: impl FnMut(usize, Option<(u32, u32)>),
    ) {
        let n = self.len();
        let half: [Option<f64>; LANES] = std::array::from_fn(|l| if l < n { a(l) } else { None });
        let walled = axes.iter().all(|ax| !ax.periodic && ax.n >= 2);
        if n != LANES || !walled || half.iter().any(|h| h.is_none()) {
            for (l, h) in half.iter().enumerate().take(n) {
                let z = self.row(l).set(axes, x(l), *h);
                span(l, z);
            }
            return;
        }
        // The half-widths and their reciprocals as lanes (`Half` per lane).
        let k: [Half; LANES] = half.map(|h| Half::new(h).expect("kernel rows"));
        let k = (k.map(|k| k.a), k.map(|k| k.inv_a));
        let xs: [[f64; 3]; LANES] = std::array::from_fn(&x);
        let mut z_lo = [u32::MAX; LANES];
        let mut z_hi = [0u32; LANES];
        // Two loops by set kind, as in `RowMut::set`.
        for d in 0..3 {
            let xd: [f64; LANES] = std::array::from_fn(|l| xs[l][d]);
            let (lo, m) = self.lanes_kind::<false>(d, &axes[d], &xd, &k);
            if d == 2 {
                Self::z_span(&lo, &m, &mut z_lo, &mut z_hi);
            }
        }
        for d in 0..3 {
            let xd: [f64; LANES] = std::array::from_fn(|l| xs[l][d]);
            let (lo, m) = self.lanes_kind::<true>(3 + d, &axes[d], &xd, &k);
            if d == 2 {
                Self::z_span(&lo, &m, &mut z_lo, &mut z_hi);
            }
        }
        for l in 0..LANES {
            span(l, (z_lo[l] <= z_hi[l]).then_some((z_lo[l], z_hi[l])));
        }
    }

    /// The z span of sets `lo`, `m` (non-empty ones) into `(z_lo, z_hi)`.
    #[inline(always)]
    fn z_span(lo: &[u32; LANES], m: &[u32; LANES], z_lo: &mut [u32; LANES], z_hi: &mut [u32; LANES]) {
        for l in 0..LANES {
            if m[l] > 0 {
                z_lo[l] = z_lo[l].min(lo[l]);
                z_hi[l] = z_hi[l].max(lo[l] + m[l] - 1);
            }
        }
    }

    /// Set `s` (a cell set, or with `FACE` a velocity set) of every row,
    /// dispatched on its room (fixed per grid, so always the same arm).
    #[inline(always)]
    fn lanes_kind<const FACE: bool>(
        &mut self,
        s: usize,
        ax: &Axis,
        x: &[f64; LANES],
        k: &([f64; LANES], [f64; LANES]),
    ) -> ([u32; LANES], [u32; LANES]) {
        match self.cap[s] {
            1 => self.lanes_into::<2, FACE>(s, ax, x, k),
            2 => self.lanes_into::<3, FACE>(s, ax, x, k),
            3 => self.lanes_into::<4, FACE>(s, ax, x, k),
            4 => self.lanes_into::<5, FACE>(s, ax, x, k),
            5 => self.lanes_into::<6, FACE>(s, ax, x, k),
            6 => self.lanes_into::<7, FACE>(s, ax, x, k),
            7 => self.lanes_into::<8, FACE>(s, ax, x, k),
            _ => self.lanes_into::<{ MAX_W + 1 }, FACE>(s, ax, x, k),
        }
    }

    /// Set `s` of every row through [`lanes_set`] with `B` bounds (`B - 1`
    /// is the set's room); returns each row's first index and count. Not
    /// inlined: a grid uses one arm per set, and the sixteen arms inlined
    /// made `set` 70 kB of code, slower than the rows one at a time.
    #[inline(never)]
    fn lanes_into<const B: usize, const FACE: bool>(
        &mut self,
        s: usize,
        ax: &Axis,
        x: &[f64; LANES],
        k: &([f64; LANES], [f64; LANES]),
    ) -> ([u32; LANES], [u32; LANES]) {
        let (lo, m, w) = lanes_set::<B, FACE>(ax, self.inv_h[s % 3], x, &k.0, &k.1);
        let (off, cap) = (self.off[s], self.cap[s].min(B - 1));
        let lo_u: [u32; LANES] = lo.map(|v| v as u32);
        let m_u: [u32; LANES] = m.map(|v| v as u32);
        for l in 0..LANES {
            assert!(m_u[l] as usize <= cap, "a kernel over {} volumes, room for {cap}", m_u[l]);
            let head = &mut self.heads[l];
            head.lo[s] = lo_u[l];
            head.len[s] = m_u[l] as u8;
            let row = &mut self.w[l * self.stride + off..l * self.stride + off + cap];
            for (q, v) in row.iter_mut().enumerate() {
                *v = w[q][l];
            }
        }
        (lo_u, m_u)
    }
}

impl WeightTable {
    /// A table for the grid of `axes` with room for kernels of half-width up
    /// to `a` (m; `None`: the centroid method, one volume per set).
    pub fn new(axes: &[Axis; 3], a: Option<f64>) -> Self {
        let mut t = Self {
            wrap: std::array::from_fn(|d| if axes[d].periodic { axes[d].n as u32 } else { u32::MAX }),
            periodic: axes.iter().any(|a| a.periodic),
            inv_h: axes.map(|a| 1.0 / a.h),
            ..Default::default()
        };
        t.reserve_width(axes, a);
        t
    }

    /// Room for kernels of half-width up to `a` (m): a new layout (the rows'
    /// contents are lost) when the present one is too small.
    pub fn reserve_width(&mut self, axes: &[Axis; 3], a: Option<f64>) {
        let cap: [usize; 6] = std::array::from_fn(|s| match a {
            None => 1,
            Some(a) => max_span(a, axes[s % 3].h).min(MAX_W),
        });
        if self.stride > 0 && (0..6).all(|s| cap[s] <= self.cap[s]) {
            return;
        }
        self.cap = cap;
        let mut o = 0;
        for (off, c) in self.off.iter_mut().zip(cap) {
            *off = o;
            o += c;
        }
        self.stride = o;
        let n = self.heads.len();
        self.w.clear();
        self.w.resize(n * o, 0.0);
        self.forget();
    }

    /// Rows for `n` particles (new rows without valid weights).
    pub fn resize(&mut self, n: usize) {
        self.heads.resize(n, Head::default());
        self.w.resize(n * self.stride, 0.0);
        self.keys.resize(n, NO_KEY);
    }

    /// Mark every row's weights as not valid: the next keyed fill
    /// ([`WeightTable::par_batches_keyed_mut`]) sets them all.
    pub fn forget(&mut self) {
        if self.keyed {
            self.keys.iter_mut().for_each(|k| *k = NO_KEY);
            self.keyed = false;
        }
    }

    /// What the weights of a particle at `x` (m) with kernel half-width `a`
    /// (m; `None`: centroid) depend on, as bits: the same key, the same
    /// weights (the axes are the table's for its life).
    #[inline(always)]
    pub fn key(x: [f64; 3], a: Option<f64>) -> [u64; 4] {
        // Centroid: a NaN pattern no half-width takes (nor NO_KEY).
        [x[0].to_bits(), x[1].to_bits(), x[2].to_bits(), a.map_or(u64::MAX - 1, f64::to_bits)]
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.heads.len()
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.heads.is_empty()
    }

    /// The row of particle `i`.
    #[inline(always)]
    pub fn row(&self, i: usize) -> Row<'_> {
        Row {
            periodic: self.periodic,
            head: &self.heads[i],
            w: &self.w[i * self.stride..(i + 1) * self.stride],
            off: &self.off,
            wrap: &self.wrap,
        }
    }

    /// The rows to fill in batches of [`LANES`] (the last one shorter), in
    /// parallel, in particle order.
    pub fn par_batches_mut(&mut self) -> impl IndexedParallelIterator<Item = RowsMut<'_>> {
        Self::batches(
            &mut self.heads,
            &mut self.w,
            (&self.off, &self.cap, &self.wrap, &self.inv_h, self.stride),
        )
    }

    /// [`WeightTable::par_batches_mut`] with the rows' keys: `key(i)` is
    /// row `i`'s ([`WeightTable::key`]), or `None` for a row to be set
    /// whatever it held (a particle that moves). Each batch comes with
    /// whether the keys of all its rows are unchanged (its weights then
    /// stand and need not be set); a changed batch takes the new keys.
    pub fn par_batches_keyed_mut<'s, K>(&'s mut self, key: K) -> impl IndexedParallelIterator<Item = (RowsMut<'s>, bool)> + 's
    where
        K: Fn(usize) -> Option<[u64; 4]> + Sync + Send + 's,
    {
        self.keyed = true;
        let layout = (&self.off, &self.cap, &self.wrap, &self.inv_h, self.stride);
        Self::batches(&mut self.heads, &mut self.w, layout)
            .zip(self.keys.par_chunks_mut(LANES))
            .enumerate()
            .map(move |(c, (rows, old))| {
                let mut same = true;
                for (l, k) in old.iter_mut().enumerate() {
                    let new = key(c * LANES + l).unwrap_or(NO_KEY);
                    // A row without a key never counts as unchanged.
                    same &= *k == new && new != NO_KEY;
                    if *k != new {
                        *k = new;
                    }
                }
                (rows, same)
            })
    }

    /// The batches of [`WeightTable::par_batches_mut`] from the table's
    /// parts.
    fn batches<'s>(
        heads: &'s mut [Head],
        w: &'s mut [f64],
        (off, cap, wrap, inv_h, stride): Layout<'s>,
    ) -> impl IndexedParallelIterator<Item = RowsMut<'s>> {
        heads
            .par_chunks_mut(LANES)
            .zip(w.par_chunks_mut((LANES * stride).max(1)))
            .map(move |(heads, w)| RowsMut {
                heads,
                w,
                stride,
                off,
                cap,
                wrap,
                inv_h,
            })
    }

    /// The rows to fill, in parallel, in particle order.
    pub fn par_rows_mut(&mut self) -> impl IndexedParallelIterator<Item = RowMut<'_>> {
        let (off, cap, wrap, inv_h) = (&self.off, &self.cap, &self.wrap, &self.inv_h);
        self.heads
            .par_iter_mut()
            .zip(self.w.par_chunks_mut(self.stride.max(1)))
            .map(move |(head, w)| RowMut {
                head,
                w,
                off,
                cap,
                wrap,
                inv_h,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ax(n: usize, h: f64, periodic: bool) -> Axis {
        Axis { x0: 0.1, h, n, periodic }
    }

    #[test]
    fn p_is_the_integral_of_delta() {
        // P(1) - P(-1) = 1 and P' = a delta (numerical derivative).
        assert!((p_int(1.0) - p_int(-1.0) - 1.0).abs() < 1e-15);
        for &s in &[-0.9, -0.3, 0.0, 0.5, 0.99] {
            let h = 1e-6;
            let dp = (p_int(s + h) - p_int(s - h)) / (2.0 * h);
            assert!((dp - delta(s, 1.0)).abs() < 1e-8, "{s}");
        }
    }

    /// Sum to one in the bulk, next to each wall (mirror), on periodic axes
    /// (wrap), for cells and staggered volumes, kernel and centroid.
    #[test]
    fn weights_sum_to_one_everywhere() {
        let h = 2.5e-3;
        for (n, periodic) in [(12, false), (12, true), (2, true), (3, true), (2, false), (3, false)] {
            let a = ax(n, h, periodic);
            for &half in &[0.4 * h, h, 1.5 * h, 3.0 * h] {
                if check_width(&a, half).is_err() {
                    continue;
                }
                for k in 0..=400 {
                    let x = a.x0 + a.length() * k as f64 / 400.0;
                    for m in [Some(half), None] {
                        let c = cell_weights(&a, x, m);
                        let f = face_weights(&a, x, m);
                        assert!((c.sum() - 1.0).abs() < 4e-16, "cells x {x} a {m:?}: {}", c.sum() - 1.0);
                        assert!((f.sum() - 1.0).abs() < 4e-16, "faces x {x} a {m:?}: {}", f.sum() - 1.0);
                        assert!(c.w[..c.len].iter().chain(&f.w[..f.len]).all(|&w| w >= -1e-17));
                        if !periodic {
                            assert!(f.idx[..f.len].iter().all(|&i| (1..n as u32).contains(&i)));
                        }
                    }
                }
            }
        }
    }

    /// Away from walls the weight of a cell is the kernel's integral over it;
    /// the first moment is the particle position (the kernel is symmetric).
    #[test]
    fn bulk_weights_are_exact_integrals_and_centred() {
        let a = ax(20, 1e-3, false);
        let x = a.x0 + 10.37e-3;
        let half = 1.6e-3;
        let c = cell_weights(&a, x, Some(half));
        let mut mean = 0.0;
        for q in 0..c.len {
            let i = c.idx[q] as f64;
            // Simpson on 2000 panels of the kernel over the cell.
            let (lo, hi) = (a.x0 + i * a.h, a.x0 + (i + 1.0) * a.h);
            let m = 2000;
            let dx = (hi - lo) / m as f64;
            let mut s = 0.0;
            for t in 0..=m {
                let wgt = if t == 0 || t == m {
                    1.0
                } else if t % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                s += wgt * delta(lo + t as f64 * dx - x, half);
            }
            s *= dx / 3.0;
            assert!((s - c.w[q]).abs() < 1e-9, "cell {i}: {s} vs {}", c.w[q]);
            mean += c.w[q] * (lo + 0.5 * a.h);
        }
        // Cell-centre moment: exact for a symmetric kernel only up to the
        // kernel's spread inside cells; within a tenth of a cell here.
        assert!((mean - x).abs() < 0.1 * a.h);
    }

    #[test]
    fn too_wide_kernels_are_refused() {
        assert!(check_width(&ax(4, 1e-3, false), 3e-3).is_ok());
        assert!(check_width(&ax(4, 1e-3, false), 4.5e-3).is_err());
        assert!(check_width(&ax(4, 1e-3, true), 2.5e-3).is_err());
        assert!(check_width(&ax(100, 1e-3, false), 3.6e-3).is_err());
    }

    /// The packed rows hold the weights of [`ParticleWeights`] bit for bit,
    /// with the same (wrapped) indices, on walled and periodic axes, for the
    /// kernel and the centroid method, after the table grows for a wider one.
    #[test]
    fn packed_rows_match_particle_weights() {
        let axes = [ax(5, 1e-3, false), ax(3, 1.2e-3, true), ax(7, 1e-3, true)];
        let xs: Vec<[f64; 3]> = (0..200)
            .map(|k| {
                let t = k as f64 / 199.0;
                [0.1 + 5e-3 * t, 0.1 + 3.6e-3 * (1.0 - t), 0.1 + 7e-3 * (t * 7.3).fract()]
            })
            .collect();
        for a in [Some(0.5e-3), None, Some(1.7e-3)] {
            let mut t = WeightTable::new(&axes, Some(0.5e-3));
            t.reserve_width(&axes, a);
            t.resize(xs.len());
            let mut rows: Vec<RowMut> = t.par_rows_mut().collect();
            for (r, x) in rows.iter_mut().zip(&xs) {
                r.set(&axes, *x, a);
            }
            drop(rows);
            for (i, x) in xs.iter().enumerate() {
                let pw = ParticleWeights::new(&axes, *x, a);
                for comp in [None, Some(0), Some(1), Some(2)] {
                    let (mut u, mut v) = (Vec::new(), Vec::new());
                    for_each_weight(pw.axes(comp), |i, j, k, w| u.push((i, j, k, w.to_bits())));
                    for_each_weight(t.row(i).axes(comp), |i, j, k, w| v.push((i, j, k, w.to_bits())));
                    assert_eq!(u, v, "particle {i} at {x:?}, a {a:?}, component {comp:?}");
                }
            }
        }
    }

    /// Rows filled in batches ([`RowsMut::set`]) hold the weights and z spans
    /// of rows filled one at a time ([`RowMut::set`]), bit for bit: walled
    /// axes (the vector lanes, with particles at, beyond and near both ends,
    /// of mixed sizes), a short last batch, and the row-by-row fallbacks
    /// (a periodic axis, the centroid method, a single-cell axis).
    #[test]
    fn batched_rows_match_particle_weights() {
        let walled = [ax(5, 1e-3, false), ax(3, 1.2e-3, false), ax(7, 1e-3, false)];
        let cases = [
            (walled, Some(0.5e-3)),
            (walled, Some(1.7e-3)),
            ([ax(5, 1e-3, false), ax(3, 1.2e-3, true), ax(7, 1e-3, false)], Some(0.5e-3)),
            (walled, None),
            ([ax(5, 1e-3, false), ax(1, 1.2e-3, false), ax(7, 1e-3, false)], Some(0.5e-3)),
        ];
        let n = 203;
        let xs: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let t = k as f64 / (n - 1) as f64;
                // Slightly beyond both ends too (clamped to the axis).
                [
                    0.1 - 1e-4 + 5.2e-3 * t,
                    0.1 + 3.7e-3 * (t * 5.1).fract() - 5e-5,
                    0.1 + 7e-3 * (t * 7.3).fract(),
                ]
            })
            .collect();
        // Mixed sizes within a batch: 0.6 to 1 times the widest kernel.
        let scale = |i: usize| 1.0 - 0.4 * ((i * 37) % 11) as f64 / 10.0;
        for (axes, a) in cases {
            let half = |i: usize| a.map(|a| a * scale(i));
            let mut one = WeightTable::new(&axes, a);
            one.resize(n);
            let spans_one: Vec<Option<(u32, u32)>> = one
                .par_rows_mut()
                .enumerate()
                .map(|(i, mut r)| r.set(&axes, xs[i], half(i)))
                .collect();
            let mut batched = WeightTable::new(&axes, a);
            batched.resize(n);
            let mut spans = vec![None; n];
            for (c, (mut rows, sp)) in batched
                .par_batches_mut()
                .collect::<Vec<_>>()
                .into_iter()
                .zip(spans.chunks_mut(LANES))
                .enumerate()
            {
                let i0 = c * LANES;
                rows.set(&axes, |l| xs[i0 + l], |l| half(i0 + l), |l, z| sp[l] = z);
            }
            assert_eq!(spans, spans_one, "z spans, axes {axes:?}, a {a:?}");
            for (i, x) in xs.iter().enumerate() {
                for comp in [None, Some(0), Some(1), Some(2)] {
                    let (mut u, mut v) = (Vec::new(), Vec::new());
                    for_each_weight(one.row(i).axes(comp), |i, j, k, w| u.push((i, j, k, w.to_bits())));
                    for_each_weight(batched.row(i).axes(comp), |i, j, k, w| v.push((i, j, k, w.to_bits())));
                    assert_eq!(u, v, "particle {i} at {x:?}, a {a:?}, component {comp:?}, axes {axes:?}");
                }
            }
        }
    }

    /// Records the volumes a [`RunVisitor`] is given, with their weights.
    struct Record(Vec<(usize, u64)>);
    impl RunVisitor for Record {
        fn covers(&self, lo: usize, hi: usize) -> bool {
            lo <= hi
        }
        unsafe fn run_unchecked<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64) {
            for (a, w) in wx.iter().enumerate() {
                self.0.push((start + a, (w * wyz).to_bits()));
            }
        }
        fn one(&mut self, idx: usize, w: f64) {
            self.0.push((idx, w.to_bits()));
        }
    }

    /// [`visit_runs`] gives the volumes of [`for_each_weight`] in the same
    /// order with the same weight bits: runs of 1 to 4 volumes, longer runs
    /// (the wide kernel) and wrapping runs, on walled and periodic axes.
    #[test]
    fn runs_visit_the_weights_in_order_bit_for_bit() {
        let periodic = [[false, false, false], [true, false, true], [false, true, false]];
        let xs: Vec<[f64; 3]> = (0..150)
            .map(|k| {
                let t = k as f64 / 149.0;
                [
                    0.1 + 6e-3 * (t * 3.1).fract(),
                    0.1 + 3.6e-3 * (1.0 - t),
                    0.1 + 7e-3 * (t * 7.3).fract(),
                ]
            })
            .collect();
        for per in periodic {
            let axes = [ax(6, 1e-3, per[0]), ax(3, 1.2e-3, per[1]), ax(7, 1e-3, per[2])];
            let g = crate::grid::Grid::new([6, 3, 7], [6e-3, 3.6e-3, 7e-3], [0.1; 3]);
            for a in [None, Some(0.4e-3), Some(1.1e-3), Some(1.6e-3)] {
                let mut t = WeightTable::new(&axes, a);
                t.resize(xs.len());
                let mut rows: Vec<RowMut> = t.par_rows_mut().collect();
                for (r, x) in rows.iter_mut().zip(&xs) {
                    r.set(&axes, *x, a);
                }
                drop(rows);
                let mut lengths = std::collections::BTreeSet::new();
                for (i, x) in xs.iter().enumerate() {
                    for comp in [None, Some(0), Some(1), Some(2)] {
                        let row = t.row(i);
                        let mut u = Vec::new();
                        for_each_weight(row.axes(comp), |i, j, k, w| u.push((g.idx(i, j, k), w.to_bits())));
                        let mut v = Record(Vec::new());
                        visit_runs(&row, comp, &g, &mut v);
                        assert_eq!(u, v.0, "particle {i} at {x:?}, a {a:?}, component {comp:?}, periodic {per:?}");
                        lengths.insert(row.axes(comp)[0].count());
                    }
                }
                if a == Some(1.6e-3) {
                    assert!(lengths.contains(&5), "the wide kernel has runs of 5 volumes: {lengths:?}");
                }
            }
        }
    }

    /// Four fields interleaved and one apart give the bits of five apart,
    /// on runs and (periodic, wrapping) one volume at a time.
    #[test]
    fn packed_gather_matches_separate_fields() {
        let g = crate::grid::Grid::new([6, 3, 7], [6e-3, 3.6e-3, 7e-3], [0.1; 3]);
        let f = |q: usize, c: usize| ((c * 7919 + q * 104_729) % 1000) as f64 * 1e-3 - 0.37;
        let fields: Vec<Vec<f64>> = (0..5).map(|q| (0..g.len()).map(|c| f(q, c)).collect()).collect();
        let packed: Vec<[f64; 4]> = (0..g.len()).map(|c| [f(0, c), f(1, c), f(2, c), f(3, c)]).collect();
        for per in [false, true] {
            let axes = [ax(6, 1e-3, per), ax(3, 1.2e-3, false), ax(7, 1e-3, per)];
            for a in [Some(0.4e-3), Some(1.3e-3), None] {
                let mut t = WeightTable::new(&axes, a);
                t.resize(3);
                for (k, mut r) in t.par_rows_mut().collect::<Vec<_>>().into_iter().enumerate() {
                    r.set(
                        &axes,
                        [0.1 + 0.3e-3 + 2.1e-3 * k as f64, 0.1 + 1.9e-3, 0.1 + 6.8e-3 - 3e-3 * k as f64],
                        a,
                    );
                }
                for i in 0..3 {
                    let row = t.row(i);
                    let mut apart = Gather::new([&fields[0][..], &fields[1][..], &fields[2][..], &fields[3][..], &fields[4][..]]);
                    visit_runs(&row, None, &g, &mut apart);
                    let mut pg = PackedGather::new(&packed, [&fields[4][..]]);
                    visit_runs(&row, None, &g, &mut pg);
                    let got = [pg.s4[0], pg.s4[1], pg.s4[2], pg.s4[3], pg.rest.s[0]];
                    assert_eq!(
                        got.map(f64::to_bits),
                        apart.s.map(f64::to_bits),
                        "particle {i}, a {a:?}, periodic {per}"
                    );
                }
            }
        }
    }

    #[test]
    fn tensor_product_sums_to_one_in_a_corner() {
        let axes = [ax(5, 1e-3, false), ax(3, 1.2e-3, false), ax(7, 1e-3, true)];
        let x = [0.1 + 0.4e-3, 0.1 + 3.4e-3, 0.1 + 6.95e-3];
        let pw = ParticleWeights::new(&axes, x, Some(1.2e-3));
        for comp in [None, Some(0), Some(1), Some(2)] {
            let mut s = 0.0;
            for_each_weight(pw.axes(comp), |_, _, _, w| s += w);
            assert!((s - 1.0).abs() < 1e-15, "{comp:?}: {s}");
        }
    }
}
