//! Parallel, deterministic scatter of particle contributions onto grid
//! arrays (voidage, drag coefficients and forces, species sinks).
//!
//! ## Method (choice, documented)
//! The grid's flat layout is z-major: a z-plane (ghosts included) is one
//! contiguous run of `plane` elements. The planes are grouped into slabs of
//! `thickness` planes. Each particle is binned to the slab that holds the
//! lowest plane it writes to, provided its writes span at most
//! `thickness + 1` planes; then all its writes fall inside the slab's
//! *window*, the slab and the next one. Windows of slabs of the same
//! parity never overlap, so the even slabs run in parallel, then the odd
//! ones, each visiting its particles in storage order. Particles that fit
//! no slab (a kernel wider than the slab, or one that wraps around a
//! periodic z-axis) are scattered afterwards, serially, in storage order.
//!
//! Every cell therefore receives its contributions in an order fixed by the
//! particle positions, the storage order and the slab thickness, never by
//! the number of threads: the result is bit-identical for any thread count.
//! Scanning all particles once per slab (tried first) cost more than it
//! saved; the per-slab lists are built once per gas step by a counting
//! sort.
//!
//! A scatter into arrays that start from zero ([`Slabs::scatter_fresh`])
//! lets each even slab zero its window just before its particles add to it:
//! the windows of the even slabs tile the arrays, so the zeroing runs in
//! parallel and the planes are in cache when the particles write them.
//!
//! Soundness: the writer checks every index against its slab's window
//! (`assert!`), so a wrong binning panics instead of racing.

use crate::coupling::kernel::RunVisitor;
use crate::grid::SyncPtr;
use rayon::prelude::*;

/// The smallest slab, z-planes: thin enough for a few hundred slabs on the
/// riser grid (628 planes), thick enough that the common kernels (2 to 4
/// planes) always fit.
pub const MIN_THICKNESS: usize = 4;

/// Per-slab particle lists over the z-planes of a grid.
#[derive(Debug, Clone, Default)]
pub struct Slabs {
    /// Flat elements per z-plane.
    plane: usize,
    /// Flat length of every array scattered into (`plane` times the planes).
    len: usize,
    /// Planes per slab.
    thickness: usize,
    /// Offsets of each slab's particles in `order` (`n_slabs + 1`).
    start: Vec<usize>,
    /// Particle indices, slab by slab, storage order within each slab.
    order: Vec<u32>,
    /// Particles that fit no slab.
    leftover: Vec<u32>,
    /// Scratch: the slab of each particle ([`LEFTOVER`], [`NOTHING`]).
    slab_of: Vec<u32>,
    /// Scratch of the counting sort.
    next: Vec<usize>,
}

/// Slab number of a particle scattered in the serial pass.
const LEFTOVER: u32 = u32::MAX;
/// Slab number of a particle that writes nothing.
const NOTHING: u32 = u32::MAX - 1;

/// Adds into the scattered arrays, within one slab's window.
pub struct Writer<'a> {
    /// Only the writer dereferences them, inside the window it checks.
    ptrs: &'a [SyncPtr],
    lo: usize,
    hi: usize,
}

/// One array of a [`Writer`], its pointer held in a register: adds through a
/// `Writer` reload the array's pointer after every store (the compiler cannot
/// tell that a store into the grid leaves the pointer table alone), which
/// made the deposition's adds wait on loads.
#[derive(Clone, Copy)]
pub struct Lane<'w> {
    p: *mut f64,
    lo: usize,
    hi: usize,
    _writer: std::marker::PhantomData<&'w mut ()>,
}

impl Lane<'_> {
    /// `array[idx] += v`.
    ///
    /// # Panics
    /// If `idx` lies outside the window of the slab being scattered (a
    /// binning error).
    #[inline(always)]
    pub fn add(&mut self, idx: usize, v: f64) {
        assert!(
            idx >= self.lo && idx < self.hi,
            "scatter index {idx} outside the slab window {}..{}",
            self.lo,
            self.hi
        );
        // SAFETY: `idx < hi <= len` of every array (checked in `scatter`),
        // and the windows of slabs scattered at the same time are disjoint,
        // so no other thread touches this element meanwhile; a lane lives no
        // longer than its writer, which lives within one slab's (or the
        // serial) pass.
        unsafe { *self.p.add(idx) += v }
    }

    /// `array[start + a] += v[a]` for `a < N`, without a window test: the
    /// caller tests the whole stencil once ([`Lane::covers`], through
    /// [`RunVisitor::covers`]).
    ///
    /// # Safety
    /// `start..start + N` lies inside the window.
    #[inline(always)]
    pub unsafe fn add_run_unchecked<const N: usize>(&mut self, start: usize, v: [f64; N]) {
        for (a, x) in v.into_iter().enumerate() {
            // SAFETY: as in `add`, for every index of the run, which the
            // caller guarantees lies inside the window.
            unsafe { *self.p.add(start + a) += x }
        }
    }

    /// Whether `lo..hi` lies inside the window.
    #[inline(always)]
    pub fn covers(&self, lo: usize, hi: usize) -> bool {
        lo >= self.lo && lo <= hi && hi <= self.hi
    }
}

/// A scatter of one particle into `L` arrays as a [`RunVisitor`]: the
/// volume of weight `w` receives `val(w)[l]` in array `l`, the volumes of
/// each array in the order of [`crate::coupling::kernel::for_each_weight`].
pub struct Scatter<'w, const L: usize, F: Fn(f64) -> [f64; L]> {
    pub lanes: [Lane<'w>; L],
    pub val: F,
}

impl<const L: usize, F: Fn(f64) -> [f64; L]> RunVisitor for Scatter<'_, L, F> {
    #[inline(always)]
    fn covers(&self, lo: usize, hi: usize) -> bool {
        self.lanes.iter().all(|l| l.covers(lo, hi))
    }
    #[inline(always)]
    unsafe fn run_unchecked<const N: usize>(&mut self, start: usize, wx: &[f64; N], wyz: f64) {
        let v: [[f64; L]; N] = std::array::from_fn(|a| (self.val)(wx[a] * wyz));
        for (l, lane) in self.lanes.iter_mut().enumerate() {
            // SAFETY: the caller's contract: the run lies inside the window
            // that `covers` accepted.
            unsafe { lane.add_run_unchecked(start, std::array::from_fn::<f64, N, _>(|a| v[a][l])) };
        }
    }
    #[inline(always)]
    fn one(&mut self, idx: usize, w: f64) {
        for (lane, x) in self.lanes.iter_mut().zip((self.val)(w)) {
            lane.add(idx, x);
        }
    }
}

impl<'a> Writer<'a> {
    /// Lanes for the arrays `ks`.
    #[inline(always)]
    pub fn lanes<const K: usize>(&mut self, ks: [usize; K]) -> [Lane<'_>; K] {
        ks.map(|k| Lane {
            p: self.ptrs[k].0,
            lo: self.lo,
            hi: self.hi,
            _writer: std::marker::PhantomData,
        })
    }

    /// `arrays[k][idx] += v`.
    ///
    /// # Panics
    /// If `idx` lies outside the window of the slab being scattered (a
    /// binning error) or `k` names no array.
    #[inline]
    pub fn add(&mut self, k: usize, idx: usize, v: f64) {
        let [mut lane] = self.lanes([k]);
        lane.add(idx, v);
    }
}

impl Slabs {
    /// Slabs of `thickness` (at least [`MIN_THICKNESS`]) planes of `plane`
    /// elements, over arrays of flat length `len`.
    pub fn new(plane: usize, len: usize, thickness: usize) -> Self {
        assert!(plane > 0 && len.is_multiple_of(plane));
        Self {
            plane,
            len,
            thickness: thickness.max(MIN_THICKNESS),
            ..Default::default()
        }
    }

    /// Planes per slab.
    pub fn thickness(&self) -> usize {
        self.thickness
    }

    /// Number of particles scattered serially after the slabs.
    pub fn leftover(&self) -> usize {
        self.leftover.len()
    }

    /// The slab of a particle that writes to z-planes `lo..=hi` (flat
    /// index / `plane`), or the leftover mark; `None`: it writes nothing.
    /// `t` is [`Slabs::thickness`].
    #[inline]
    pub fn slab_for(t: usize, planes: Option<(usize, usize)>) -> u32 {
        match planes {
            Some((lo, hi)) if hi - lo <= t => (lo / t) as u32,
            Some(_) => LEFTOVER,
            None => NOTHING,
        }
    }

    /// The per-particle slab numbers, `n` of them, for the caller to fill
    /// with [`Slabs::slab_for`] (in parallel) before [`Slabs::sort`].
    pub fn slab_of_mut(&mut self, n: usize) -> &mut [u32] {
        self.slab_of.resize(n, NOTHING);
        &mut self.slab_of
    }

    /// Bin `n` particles; `planes(i)` gives the lowest and highest z-plane
    /// (flat index / `plane`) particle `i` writes to, `None` when it writes
    /// nothing.
    pub fn bin(&mut self, n: usize, planes: impl Fn(usize) -> Option<(usize, usize)> + Sync) {
        self.slab_of.resize(n, NOTHING);
        let t = self.thickness;
        self.slab_of
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, s)| *s = Self::slab_for(t, planes(i)));
        self.sort();
    }

    /// The per-slab lists from the slab numbers (a counting sort: storage
    /// order within each slab).
    pub fn sort(&mut self) {
        let n_slabs = (self.len / self.plane).div_ceil(self.thickness);
        self.start.clear();
        self.start.resize(n_slabs + 1, 0);
        self.leftover.clear();
        for &s in &self.slab_of {
            if (s as usize) < n_slabs {
                self.start[s as usize + 1] += 1;
            }
        }
        for s in 0..n_slabs {
            self.start[s + 1] += self.start[s];
        }
        self.order.resize(self.start[n_slabs], 0);
        self.next.clear();
        self.next.extend_from_slice(&self.start);
        for (i, &s) in self.slab_of.iter().enumerate() {
            if (s as usize) < n_slabs {
                self.order[self.next[s as usize]] = i as u32;
                self.next[s as usize] += 1;
            } else if s == LEFTOVER {
                self.leftover.push(i as u32);
            }
        }
    }

    /// Scatter the binned particles: `f(i, writer)` adds particle `i`'s
    /// contributions with `writer.add(k, idx, v)` into `arrays[k][idx]`.
    pub fn scatter<F>(&self, arrays: &mut [&mut [f64]], f: F)
    where
        F: Fn(usize, &mut Writer) + Sync,
    {
        self.scatter_with(arrays, false, f)
    }

    /// [`Slabs::scatter`] into arrays that start from zero: each even slab
    /// zeroes its window (the windows of the even slabs tile the arrays)
    /// before its particles add to it, in parallel and while those planes
    /// are about to be written. The same bits as zeroing the arrays first;
    /// a separate serial pass over them cost a pass of memory traffic (the
    /// riser's deposition zeroes eight arrays of 1 MB every gas step).
    pub fn scatter_fresh<F>(&self, arrays: &mut [&mut [f64]], f: F)
    where
        F: Fn(usize, &mut Writer) + Sync,
    {
        self.scatter_with(arrays, true, f)
    }

    fn scatter_with<F>(&self, arrays: &mut [&mut [f64]], zero: bool, f: F)
    where
        F: Fn(usize, &mut Writer) + Sync,
    {
        assert!(
            arrays.iter().all(|a| a.len() == self.len),
            "scatter arrays must all have the grid's length"
        );
        let n_slabs = self.start.len().saturating_sub(1);
        if zero && n_slabs == 0 {
            // Never binned: no slab zeroes anything.
            arrays.iter_mut().for_each(|a| a.fill(0.0));
        }
        let ptrs: Vec<SyncPtr> = arrays.iter_mut().map(|a| SyncPtr(a.as_mut_ptr())).collect();
        let window = self.thickness * self.plane;
        for parity in 0..2 {
            (0..n_slabs.div_ceil(2)).into_par_iter().for_each(|h| {
                let s = 2 * h + parity;
                if s >= n_slabs {
                    return;
                }
                let (lo, hi) = (s * window, ((s + 2) * window).min(self.len));
                if zero && parity == 0 {
                    for p in &ptrs {
                        // SAFETY: `lo..hi` lies in every array (`hi <= len`,
                        // checked above), and the windows of the even slabs
                        // are disjoint: no other thread touches these
                        // elements during the even pass.
                        unsafe { std::ptr::write_bytes(p.0.add(lo), 0, hi - lo) };
                    }
                }
                if self.start[s] == self.start[s + 1] {
                    return;
                }
                let mut w = Writer { ptrs: &ptrs, lo, hi };
                for &i in &self.order[self.start[s]..self.start[s + 1]] {
                    f(i as usize, &mut w);
                }
            });
        }
        let mut w = Writer {
            ptrs: &ptrs,
            lo: 0,
            hi: self.len,
        };
        for &i in &self.leftover {
            f(i as usize, &mut w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each particle adds 1 at a few planes: the totals match a serial
    /// scatter, whatever the thread count, with leftovers and empty slabs.
    #[test]
    fn slab_scatter_matches_serial_and_is_thread_independent() {
        let (plane, planes) = (6, 40);
        let n = 500;
        let lo = |i: usize| (i * 7919) % planes;
        let span = |i: usize| if i.is_multiple_of(97) { 9 } else { 1 + i % 3 };
        let ranges = |i: usize| {
            let l = lo(i);
            let h = (l + span(i) - 1).min(planes - 1);
            Some((l, h))
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut s = Slabs::new(plane, plane * planes, 4);
                s.bin(n, ranges);
                let mut a = vec![0.0; plane * planes];
                let mut b = vec![0.0; plane * planes];
                s.scatter(&mut [&mut a, &mut b], |i, w| {
                    let (l, h) = ranges(i).unwrap();
                    for k in l..=h {
                        w.add(0, k * plane + i % plane, 1.0 + i as f64 * 1e-3);
                        w.add(1, k * plane, 0.1);
                    }
                });
                (a, b, s.leftover())
            })
        };
        let (a1, b1, left) = run(1);
        assert!(left > 0, "the wide particles go to the serial pass");
        let mut ser = vec![0.0; plane * planes];
        for i in 0..n {
            let (l, h) = ranges(i).unwrap();
            for k in l..=h {
                ser[k * plane + i % plane] += 1.0 + i as f64 * 1e-3;
            }
        }
        for (x, y) in a1.iter().zip(&ser) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        let tot: f64 = b1.iter().sum();
        let expect: f64 = (0..n).map(|i| ranges(i).map(|(l, h)| (h - l + 1) as f64 * 0.1).unwrap()).sum();
        assert!((tot - expect).abs() < 1e-9);
        let (a3, b3, _) = run(3);
        assert!(a1.iter().zip(&a3).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(b1.iter().zip(&b3).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    /// A fresh scatter into arrays full of stale values gives the bits of a
    /// scatter into zeroed arrays, with empty slabs between busy ones, an
    /// odd number of slabs, leftovers, and before any binning.
    #[test]
    fn fresh_scatter_zeroes_every_slab_first() {
        let (plane, planes) = (6, 41);
        let n = 60;
        // Particles in the lower half only: the upper slabs stay empty.
        let ranges = |i: usize| {
            let l = (i * 7) % 20;
            Some((l, (l + if i == 13 { 9 } else { i % 3 }).min(planes - 1)))
        };
        let add = |i: usize, w: &mut Writer| {
            let (l, h) = ranges(i).unwrap();
            for k in l..=h {
                w.add(0, k * plane + i % plane, 1.0 + i as f64 * 1e-3);
            }
        };
        let mut s = Slabs::new(plane, plane * planes, 4);
        s.bin(n, ranges);
        assert!(s.leftover() > 0);
        let mut zeroed = vec![0.0; plane * planes];
        s.scatter(&mut [&mut zeroed], add);
        let mut stale: Vec<f64> = (0..plane * planes).map(|k| k as f64 - 3.5).collect();
        s.scatter_fresh(&mut [&mut stale], add);
        assert!(zeroed.iter().zip(&stale).all(|(a, b)| a.to_bits() == b.to_bits()));
        // Never binned: nothing is added, and the array is still zeroed.
        let unbinned = Slabs::new(plane, plane * planes, 4);
        let mut stale = vec![2.0; plane * planes];
        unbinned.scatter_fresh(&mut [&mut stale], |_, _| {});
        assert!(stale.iter().all(|&v| v == 0.0));
    }

    #[test]
    #[should_panic(expected = "outside the slab window")]
    fn writes_outside_the_window_panic() {
        let mut s = Slabs::new(2, 40, 4);
        s.bin(1, |_| Some((0, 1)));
        let mut a = vec![0.0; 40];
        s.scatter(&mut [&mut a], |_, w| w.add(0, 39, 1.0));
    }
}
