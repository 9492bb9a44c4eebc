//! Tangential springs of particle–wall contacts, kept only for the walls
//! that can touch each particle before the next neighbour-list build. Each
//! "spring" here is the contact's whole [`History`]: the tangential spring
//! and the impulse window's band state ([`super::contacts::window`]).
//!
//! A spring per particle and wall (the first layout) cost 24 bytes per wall
//! and particle (32 with the band state): 144 bytes per particle in a box,
//! 11.5 MB at 80,000 particles, although only the particles next to a wall
//! ever use one. Here
//! each particle has a slot for each wall whose plane is closer to its centre
//! than `radius + cut` when the layout is made (at each build, `cut` the
//! skin), the slots of particle `i` at `start[i]..start[i+1]` in increasing
//! wall index (the order the wall kernel adds the wall forces in, so that the
//! sums do not change).
//!
//! Why the slots suffice: between two builds a particle moves at most half
//! the skin (see [`super::neighbor::PairList::needs_rebuild`]), so a wall
//! farther than `radius + skin` at the build stays farther than
//! `radius + skin / 2`, out of reach of a kernel whose impulse window reaches
//! at most `skin / 2` past the surface ([`WallSprings::reach`]). When the
//! window reaches farther (fast particles, a small skin), the wall kernel relayouts
//! the slots at the current positions with a cut that covers twice that
//! reach ([`WallSprings::ensure_reach`]). A spring in use (a contact at the
//! last step: a tangential spring or a band state that is not zero) keeps
//! its slot at a relayout whatever the cut.
//!
//! When the storage order of the particles changes (a removal, a re-sort)
//! the springs in use are stashed by (particle id, wall) and picked up by the
//! next layout, as the pair list does with its springs.

use super::contacts::History;
use super::particles::Particles;
use super::walls::Wall;
use rayon::prelude::*;

/// Particles per parallel chunk of a layout.
const CHUNK: usize = 1024;

/// The wall springs and the slots they live in.
#[derive(Debug, Clone, Default)]
pub struct WallSprings {
    /// Per particle, its slots: `start[i]..start[i+1]` (`n + 1` entries
    /// for the particles the layout was made for).
    start: Vec<u32>,
    /// Per slot, the index of its wall.
    wall: Vec<u32>,
    /// Per slot, the contact's history (all zero when not in contact).
    spring: Vec<History>,
    /// How far past a particle's surface (m) the wall kernel may look
    /// before the layout must be remade.
    reach: f64,
    /// The springs in use by (particle id, wall), stashed before the
    /// storage order of the particles changed.
    carry: Option<Stash>,
    /// The next layout's arrays and the walls' bit masks per particle,
    /// kept from layout to layout.
    next: (Vec<u32>, Vec<u32>, Vec<History>, Vec<u64>),
}

/// Springs by (particle id, wall), sorted by both, as three arrays (so that
/// one particle's walls and springs are slices, as in the slots).
#[derive(Debug, Clone, Default)]
struct Stash {
    ids: Vec<u64>,
    walls: Vec<u32>,
    springs: Vec<History>,
}

impl Stash {
    fn of(mut v: Vec<(u64, u32, History)>) -> Stash {
        v.sort_unstable_by_key(|e| (e.0, e.1));
        Stash {
            ids: v.iter().map(|e| e.0).collect(),
            walls: v.iter().map(|e| e.1).collect(),
            springs: v.iter().map(|e| e.2).collect(),
        }
    }

    /// The walls and springs of the particle with this id.
    fn of_id(&self, id: u64) -> (&[u32], &[History]) {
        let lo = self.ids.partition_point(|&x| x < id);
        let hi = lo + self.ids[lo..].partition_point(|&x| x == id);
        (&self.walls[lo..hi], &self.springs[lo..hi])
    }
}

impl WallSprings {
    /// Whether the layout was made for `n` particles in their current order.
    pub fn fits(&self, n: usize) -> bool {
        self.carry.is_none() && self.start.len() == n + 1
    }

    /// How far past a particle's surface the kernel may test for contact
    /// with the current layout, m.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// The slot layout and the springs cut into one mutable slice per chunk
    /// of `chunk` particles (the wall kernel's parallel chunks).
    pub fn chunks_mut(&mut self, chunk: usize) -> (&[u32], &[u32], Vec<&mut [History]>) {
        let out = split_by_particles(&mut self.spring, &self.start, chunk);
        (&self.start, &self.wall, out)
    }

    /// Make the slots for the particles as they are now: a slot per wall
    /// closer than `radius + cut` (m) to a particle's centre, and one for
    /// each spring in use whatever the cut, carrying the springs over (from
    /// the stash if the storage order changed, otherwise from the old slots
    /// of the same index; particles added since have none). Afterwards the
    /// kernel may look `reach` (m) past a particle's surface.
    pub fn layout(&mut self, p: &Particles, walls: &[Wall], cut: f64, reach: f64) {
        match self.carry.take() {
            Some(stash) => {
                let ids = &p.id;
                self.layout_from(p, walls, cut, |i| stash.of_id(ids[i]));
            }
            None => {
                let (start, wall, spring) = (
                    std::mem::take(&mut self.start),
                    std::mem::take(&mut self.wall),
                    std::mem::take(&mut self.spring),
                );
                let old_n = start.len().saturating_sub(1).min(p.len());
                self.layout_from(p, walls, cut, |i| {
                    if i < old_n {
                        let (s0, s1) = (start[i] as usize, start[i + 1] as usize);
                        (&wall[s0..s1], &spring[s0..s1])
                    } else {
                        (&[], &[])
                    }
                });
                // The old arrays are the next layout's.
                self.next.0 = start;
                self.next.1 = wall;
                self.next.2 = spring;
            }
        }
        self.reach = reach;
    }

    /// [`WallSprings::layout`] with the old springs of particle `i` given by
    /// `old(i)` (walls ascending, and their springs). Two parallel passes:
    /// the walls of each particle as bit masks, then (after their counts'
    /// prefix sum) the slots.
    fn layout_from<'o, O>(&mut self, p: &Particles, walls: &[Wall], cut: f64, old: O)
    where
        O: Fn(usize) -> (&'o [u32], &'o [History]) + Sync,
    {
        let n = p.len();
        let words = walls.len().div_ceil(64).max(1);
        let (x, radius) = (&p.x[..n], &p.radius[..n]);
        let (mut start, mut wall, mut spring, mut mask) = std::mem::take(&mut self.next);
        mask.clear();
        mask.resize(n * words, 0);
        start.clear();
        start.resize(n + 1, 0);
        // Per chunk: the masks, the running count of slots in `start`
        // (from zero), and the chunk's total; then the offsets of the
        // chunks, added to their counts in parallel.
        let totals: Vec<u32> = mask
            .par_chunks_mut(CHUNK * words)
            .zip(start[1..].par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (mc, sc))| {
                let mut total = 0u32;
                for (k, (m, st)) in mc.chunks_exact_mut(words).zip(sc.iter_mut()).enumerate() {
                    let i = c * CHUNK + k;
                    let (xi, reach) = (&x[i], radius[i] + cut);
                    for (w, wl) in walls.iter().enumerate() {
                        if wl.distance(xi) < reach {
                            m[w / 64] |= 1 << (w % 64);
                        }
                    }
                    let (ow, oh) = old(i);
                    for (&w, h) in ow.iter().zip(oh) {
                        if h.in_use() {
                            m[w as usize / 64] |= 1 << (w % 64);
                        }
                    }
                    total += m.iter().map(|b| b.count_ones()).sum::<u32>();
                    *st = total;
                }
                total
            })
            .collect();
        let mut offsets = Vec::with_capacity(totals.len());
        let mut s = 0u32;
        for t in &totals {
            offsets.push(s);
            s += t;
        }
        start[1..].par_chunks_mut(CHUNK).zip(offsets.par_iter()).for_each(|(sc, &o)| {
            for st in sc {
                *st += o;
            }
        });
        let slots = s as usize;
        wall.clear();
        wall.resize(slots, 0);
        spring.clear();
        spring.resize(slots, History::default());
        // One disjoint piece of the slot arrays per chunk of particles.
        let st = &start;
        let pieces = split_by_particles(&mut wall, st, CHUNK)
            .into_par_iter()
            .zip(split_by_particles(&mut spring, st, CHUNK))
            .enumerate();
        pieces.for_each(|(c, (pw, ph))| {
            let i0 = c * CHUNK;
            let s0 = st[i0] as usize;
            for i in i0..((c + 1) * CHUNK).min(n) {
                let (ow, oh) = old(i);
                let mut k = 0;
                let mut s = st[i] as usize - s0;
                for (word, &bits) in mask[i * words..(i + 1) * words].iter().enumerate() {
                    let mut b = bits;
                    while b != 0 {
                        let w = (word * 64) as u32 + b.trailing_zeros();
                        b &= b - 1;
                        // Both run in increasing wall order.
                        while k < ow.len() && ow[k] < w {
                            k += 1;
                        }
                        pw[s] = w;
                        ph[s] = if k < ow.len() && ow[k] == w { oh[k] } else { History::default() };
                        s += 1;
                    }
                }
            }
        });
        self.start = start;
        self.wall = wall;
        self.spring = spring;
        self.next.3 = mask;
    }

    /// Remake the layout at the current positions if the kernel must look
    /// `reach` (m) past the surfaces and the layout does not allow for it:
    /// with a cut of `skin + 2 reach` (a particle moves at most `skin`
    /// from here before the next build, half a skin from where the list
    /// was built and half a skin from there), good for twice the reach.
    /// Returns whether it remade the layout.
    pub fn ensure_reach(&mut self, p: &Particles, walls: &[Wall], skin: f64, reach: f64) -> bool {
        if reach <= self.reach {
            return false;
        }
        self.layout(p, walls, skin + 2.0 * reach, 2.0 * reach);
        true
    }

    /// The springs in use by (particle id, wall), sorted: for a checkpoint,
    /// and the stash.
    pub fn in_use_by_id(&self, p: &Particles) -> Vec<(u64, u32, History)> {
        if let Some(c) = &self.carry {
            return (0..c.ids.len()).map(|k| (c.ids[k], c.walls[k], c.springs[k])).collect();
        }
        let n = self.start.len().saturating_sub(1).min(p.len());
        let mut v: Vec<(u64, u32, History)> = (0..n)
            .flat_map(|i| (self.start[i] as usize..self.start[i + 1] as usize).map(move |s| (i, s)))
            .filter(|&(_, s)| self.spring[s].in_use())
            .map(|(i, s)| (p.id[i], self.wall[s], self.spring[s]))
            .collect();
        v.sort_unstable_by_key(|e| (e.0, e.1));
        v
    }

    /// Keep the springs in use by id before the storage order of `p`
    /// changes; the next layout picks them up. The slots are released.
    pub fn stash(&mut self, p: &Particles) {
        if self.carry.is_none() {
            self.carry = Some(Stash::of(self.in_use_by_id(p)));
        }
        self.release();
    }

    /// Hand springs by (particle id, wall) to the next layout (a resumed
    /// checkpoint). Walls at or past `walls` are refused.
    pub fn restore(&mut self, springs: Vec<(u64, u32, History)>, walls: usize) -> Result<(), String> {
        if let Some(e) = springs.iter().find(|e| e.1 as usize >= walls) {
            return Err(format!("a wall spring of particle {} names wall {} of {walls}", e.0, e.1));
        }
        self.carry = Some(Stash::of(springs));
        self.release();
        Ok(())
    }

    fn release(&mut self) {
        self.start = Vec::new();
        self.wall = Vec::new();
        self.spring = Vec::new();
        self.next = Default::default();
        self.reach = 0.0;
    }
}

/// `v` (per-slot values, the slots of particle `i` at
/// `start[i]..start[i+1]`) cut into one mutable slice per chunk of `chunk`
/// particles, in order.
fn split_by_particles<'v, T>(v: &'v mut [T], start: &[u32], chunk: usize) -> Vec<&'v mut [T]> {
    let n = start.len().saturating_sub(1);
    let mut rest = v;
    let mut out = Vec::with_capacity(n.div_ceil(chunk));
    for c in 0..n.div_ceil(chunk) {
        let len = (start[((c + 1) * chunk).min(n)] - start[c * chunk]) as usize;
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
        out.push(head);
        rest = tail;
    }
    out
}
