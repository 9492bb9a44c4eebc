//! Neighbour search: linked cells and a Verlet pair list with a skin, and the
//! contact history that lives in the list.
//!
//! - Pairs `(a, b)` are stored with `id[a] < id[b]`, so a pair has one
//!   orientation whatever the storage order; each pair carries its tangential
//!   spring (`hist`).
//! - The list holds every pair closer than `R_a + R_b + skin`; it is rebuilt
//!   when a particle has moved more than half the skin since the last build,
//!   so no contact is missed in between.
//! - Forces are computed per pair, then gathered per particle through `adj`,
//!   in which each particle's pairs are sorted by the partner's id. The sum
//!   of a particle's contact forces therefore runs in the same order for any
//!   thread count, storage order, skin or rebuild interval: results are
//!   bit-identical across all of them.
//! - History survives a rebuild and a re-sort: it is carried from the old list
//!   to the new one by the pair's ids.

use super::particles::Particles;
use crate::closures::contact::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A small multiplicative hasher for id pairs (the default SipHash is slow
/// and the keys are not adversarial).
#[derive(Default)]
pub struct PairHasher(u64);

impl Hasher for PairHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type PairMap = HashMap<(u64, u64), Vec3, BuildHasherDefault<PairHasher>>;

/// One pair's contact in the current step, packed so that the gather reads
/// one cache line per pair.
#[derive(Debug, Clone, Copy, Default)]
pub struct PairOut {
    /// Contact force on a, N.
    pub force: Vec3,
    /// `n x F_t`, N: the torque on a particle is its lever arm (radius less
    /// `arm_cut`) times this.
    pub arm: Vec3,
    /// Shortening of the lever arm, m: 0 (cfddem), or half the overlap
    /// (`classic`, as LIGGGHTS).
    pub arm_cut: f64,
}

/// Bit set in an `adj` entry when the particle is the `b` side of the pair.
pub const B_SIDE: u32 = 1 << 31;

/// The Verlet pair list and its gather structure.
#[derive(Debug, Clone, Default)]
pub struct PairList {
    /// Storage index of side a (the lower id).
    pub a: Vec<u32>,
    /// Storage index of side b.
    pub b: Vec<u32>,
    /// Tangential spring of the pair, m (zero when not in contact).
    pub hist: Vec<Vec3>,
    /// What each pair's contact does this step (zero when not in contact).
    pub out: Vec<PairOut>,
    /// Per particle, the range `start[i]..start[i+1]` of `adj`.
    pub start: Vec<u32>,
    /// Pair index, with [`B_SIDE`] set when the particle is side b.
    pub adj: Vec<u32>,
    /// Springs in use keyed by id pair, taken before the storage order
    /// changes (removal, re-sort) and handed to the next build.
    carry: Option<PairMap>,
    /// Positions at the last build, m.
    pub(crate) x_ref: Vec<Vec3>,
    /// Skin length, m.
    pub skin: f64,
    /// Number of builds so far.
    pub builds: u64,
    /// Whether the list must be rebuilt before the next use (insertion, removal, re-sort).
    pub stale: bool,
    /// Whether the storage indices of the list no longer match the particles.
    stale_indices: bool,
    // Scratch buffers kept between builds (no allocation per step).
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
}

/// Geometry of the linked-cell grid.
#[derive(Debug, Clone, Copy)]
pub struct CellGrid {
    pub origin: Vec3,
    /// Cell size, m.
    pub size: f64,
    pub dims: [usize; 3],
}

impl CellGrid {
    /// A grid covering the particles with cells of at least `min_size` (m).
    pub fn covering(x: &[Vec3], min_size: f64) -> CellGrid {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in x {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if x.is_empty() {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let mut size = min_size.max(1e-12);
        // Cap the number of cells at about 4 per particle (sparse scenes).
        let cap = (4 * x.len()).max(64) as f64;
        loop {
            let n: f64 = (0..3).map(|d| ((hi[d] - lo[d]) / size).floor() + 1.0).product();
            if n <= cap {
                break;
            }
            size *= 1.26;
        }
        let dims = [0, 1, 2].map(|d| (((hi[d] - lo[d]) / size).floor() as usize) + 1);
        CellGrid { origin: lo, size, dims }
    }

    /// Cell coordinates of a point.
    #[inline(always)]
    pub fn coords(&self, p: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|d| ((((p[d] - self.origin[d]) / self.size).floor()) as isize).clamp(0, self.dims[d] as isize - 1) as usize)
    }

    /// Linear cell index.
    #[inline(always)]
    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    pub fn count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

impl PairList {
    pub fn new(skin: f64) -> Self {
        Self {
            skin,
            stale: true,
            ..Default::default()
        }
    }

    /// Number of pairs in the list.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Whether the list must be rebuilt, given the largest squared
    /// displacement since the last build (m^2) and a `margin` (m): a particle
    /// moved more than half the skin less the margin.
    pub fn needs_rebuild(&self, p: &Particles, max_disp2: f64, margin: f64) -> bool {
        if self.stale || self.x_ref.len() != p.len() {
            return true;
        }
        let half = (0.5 * self.skin - margin).max(0.0);
        max_disp2 > half * half
    }

    /// The springs in use, keyed by the pair's ids (the storage indices of the
    /// list must still match `p`).
    fn history_by_ids(&self, p: &Particles) -> PairMap {
        let mut carry = PairMap::default();
        for k in 0..self.a.len() {
            let h = self.hist[k];
            if h != Vec3::zeros() {
                carry.insert((p.id[self.a[k] as usize], p.id[self.b[k] as usize]), h);
            }
        }
        carry
    }

    /// Keep the history by ids before the storage order of `p` changes
    /// (a removal or a re-sort); the next build picks it up.
    pub fn stash_history(&mut self, p: &Particles) {
        if self.carry.is_none() && !self.stale_indices {
            self.carry = Some(self.history_by_ids(p));
        }
        self.stale_indices = true;
        self.stale = true;
    }

    /// Rebuild the list for the current positions, carrying the history over.
    pub fn build(&mut self, p: &Particles) {
        let n = p.len();
        // Carry-over map of the springs in use, keyed by id pair.
        let carry = match self.carry.take() {
            Some(c) => c,
            None => self.history_by_ids(p),
        };
        let grid = CellGrid::covering(&p.x, 2.0 * p.max_radius() + self.skin);
        // Counting sort of particles into cells (ascending index inside a cell).
        self.cell_of.clear();
        self.cell_of.extend(p.x.iter().map(|x| grid.index(grid.coords(x)) as u32));
        self.cell_start.clear();
        self.cell_start.resize(grid.count() + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..grid.count() {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        {
            let mut fill: Vec<u32> = self.cell_start[..grid.count()].to_vec();
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.cell_items[fill[c as usize] as usize] = i as u32;
                fill[c as usize] += 1;
            }
        }
        let skin = self.skin;
        let cell_start = &self.cell_start;
        let cell_items = &self.cell_items;
        // Pairs in a-major order, partners sorted by id; built in parallel
        // chunks and concatenated in order (deterministic).
        const CHUNK: usize = 512;
        let chunks: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::new();
                let mut mine: Vec<(u64, u32)> = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    mine.clear();
                    let xi = p.x[i];
                    let ri = p.radius[i];
                    let idi = p.id[i];
                    let frozen_i = p.inv_mass[i] == 0.0;
                    let ci = grid.coords(&xi);
                    for dz in -1i64..=1 {
                        let z = ci[2] as i64 + dz;
                        if z < 0 || z >= grid.dims[2] as i64 {
                            continue;
                        }
                        for dy in -1i64..=1 {
                            let y = ci[1] as i64 + dy;
                            if y < 0 || y >= grid.dims[1] as i64 {
                                continue;
                            }
                            for dx in -1i64..=1 {
                                let x = ci[0] as i64 + dx;
                                if x < 0 || x >= grid.dims[0] as i64 {
                                    continue;
                                }
                                let cell = grid.index([x as usize, y as usize, z as usize]);
                                for &j in &cell_items[cell_start[cell] as usize..cell_start[cell + 1] as usize] {
                                    let j = j as usize;
                                    if p.id[j] <= idi || (frozen_i && p.inv_mass[j] == 0.0) {
                                        continue;
                                    }
                                    let cut = ri + p.radius[j] + skin;
                                    if (p.x[j] - xi).norm_squared() < cut * cut {
                                        mine.push((p.id[j], j as u32));
                                    }
                                }
                            }
                        }
                    }
                    mine.sort_unstable();
                    out.extend(mine.iter().map(|&(_, j)| (i as u32, j)));
                }
                out
            })
            .collect();
        let npairs: usize = chunks.iter().map(Vec::len).sum();
        self.a.clear();
        self.b.clear();
        self.a.reserve(npairs);
        self.b.reserve(npairs);
        for ch in &chunks {
            for &(a, b) in ch {
                self.a.push(a);
                self.b.push(b);
            }
        }
        self.hist.clear();
        let ids = &p.id;
        self.hist.extend(
            self.a
                .iter()
                .zip(&self.b)
                .map(|(&a, &b)| carry.get(&(ids[a as usize], ids[b as usize])).copied().unwrap_or_else(Vec3::zeros)),
        );
        self.out.clear();
        self.out.resize(npairs, PairOut::default());
        // Gather structure: per particle, pairs as side b (partners of lower
        // id) then as side a (higher id), each sorted by partner id.
        self.start.clear();
        self.start.resize(n + 1, 0);
        for k in 0..npairs {
            self.start[self.a[k] as usize + 1] += 1;
            self.start[self.b[k] as usize + 1] += 1;
        }
        for i in 0..n {
            self.start[i + 1] += self.start[i];
        }
        self.adj.clear();
        self.adj.resize(2 * npairs, 0);
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        for k in 0..npairs {
            let b = self.b[k] as usize;
            self.adj[fill[b] as usize] = k as u32 | B_SIDE;
            fill[b] += 1;
        }
        for k in 0..npairs {
            let a = self.a[k] as usize;
            self.adj[fill[a] as usize] = k as u32;
            fill[a] += 1;
        }
        // Sort the b-side entries of each particle by partner (a) id.
        let (a_idx, ids) = (&self.a, &p.id);
        let start = &self.start;
        let adj = &mut self.adj;
        let mut rest: &mut [u32] = adj;
        let mut segs: Vec<&mut [u32]> = Vec::with_capacity(n);
        for i in 0..n {
            let len = (start[i + 1] - start[i]) as usize;
            let (seg, r) = rest.split_at_mut(len);
            segs.push(seg);
            rest = r;
        }
        segs.par_iter_mut().for_each(|seg| {
            let nb = seg.iter().take_while(|e| **e & B_SIDE != 0).count();
            seg[..nb].sort_unstable_by_key(|e| ids[a_idx[(*e & !B_SIDE) as usize] as usize]);
        });
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&p.x);
        self.builds += 1;
        self.stale = false;
        self.stale_indices = false;
    }
}
