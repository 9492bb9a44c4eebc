//! Particles as a struct of arrays.
//!
//! One `Vec` per property, all of the same length; a stable `id` keys contact
//! history and output, so the arrays can be re-sorted and particles removed
//! (swap-remove) without losing track of anyone. Frozen (immobile) particles
//! carry `inv_mass = inv_inertia = 0`: they take part in contacts as bodies of
//! infinite mass, and the integrator leaves them where they are.

use crate::closures::contact::Vec3;

/// `$body` once for each per-particle array of `$p` (a `Particles`), with
/// `$a` the array (`&mut Vec<_>`): the one list of the arrays for the
/// operations that treat them all alike.
macro_rules! each_array {
    ($p:expr, |$a:ident| $body:expr) => {{
        {
            let $a = &mut $p.id;
            $body;
        }
        {
            let $a = &mut $p.x;
            $body;
        }
        {
            let $a = &mut $p.v;
            $body;
        }
        {
            let $a = &mut $p.w;
            $body;
        }
        {
            let $a = &mut $p.f;
            $body;
        }
        {
            let $a = &mut $p.t;
            $body;
        }
        {
            let $a = &mut $p.radius;
            $body;
        }
        {
            let $a = &mut $p.mass;
            $body;
        }
        {
            let $a = &mut $p.inv_mass;
            $body;
        }
        {
            let $a = &mut $p.inv_inertia;
            $body;
        }
        {
            let $a = &mut $p.material;
            $body;
        }
        {
            let $a = &mut $p.active;
            $body;
        }
    }};
}

/// The particle store.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Stable identifier, unique over the run.
    pub id: Vec<u64>,
    /// Centre position, m.
    pub x: Vec<Vec3>,
    /// Velocity, m/s.
    pub v: Vec<Vec3>,
    /// Angular velocity, rad/s.
    pub w: Vec<Vec3>,
    /// Force of the current step, N.
    pub f: Vec<Vec3>,
    /// Torque of the current step, N m.
    pub t: Vec<Vec3>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg (also for frozen particles).
    pub mass: Vec<f64>,
    /// 1 / mass, 1/kg (0 for frozen particles).
    pub inv_mass: Vec<f64>,
    /// 1 / moment of inertia `(2/5) m R^2`, 1/(kg m^2) (0 for frozen particles).
    pub inv_inertia: Vec<f64>,
    /// Material index.
    pub material: Vec<u16>,
    /// Reactive (true) or inert (false), drawn at insertion.
    pub active: Vec<bool>,
    /// The next id to hand out.
    pub next_id: u64,
}

/// A new particle's properties.
#[derive(Debug, Clone, Copy)]
pub struct NewParticle {
    pub x: Vec3,
    pub v: Vec3,
    pub w: Vec3,
    /// Radius, m.
    pub radius: f64,
    /// Density, kg/m^3.
    pub density: f64,
    pub material: u16,
    pub frozen: bool,
    pub active: bool,
    /// A given id (from a file); `None` takes the next free one.
    pub id: Option<u64>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Add a particle; returns its index.
    pub fn push(&mut self, p: NewParticle) -> usize {
        let id = p.id.unwrap_or(self.next_id);
        self.next_id = self.next_id.max(id + 1);
        let mass = p.density * 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3);
        let inertia = 0.4 * mass * p.radius * p.radius;
        self.id.push(id);
        self.x.push(p.x);
        self.v.push(if p.frozen { Vec3::zeros() } else { p.v });
        self.w.push(if p.frozen { Vec3::zeros() } else { p.w });
        self.f.push(Vec3::zeros());
        self.t.push(Vec3::zeros());
        self.radius.push(p.radius);
        self.mass.push(mass);
        self.inv_mass.push(if p.frozen { 0.0 } else { 1.0 / mass });
        self.inv_inertia.push(if p.frozen { 0.0 } else { 1.0 / inertia });
        self.material.push(p.material);
        self.active.push(p.active);
        self.len() - 1
    }

    /// Release the arrays' unused capacity.
    pub fn shrink_to_fit(&mut self) {
        each_array!(self, |a| a.shrink_to_fit());
    }

    /// Remove particle `i` by swapping the last one into its place.
    pub fn swap_remove(&mut self, i: usize) {
        each_array!(self, |a| {
            a.swap_remove(i);
        });
    }

    /// Whether particle `i` is frozen.
    pub fn is_frozen(&self, i: usize) -> bool {
        self.inv_mass[i] == 0.0
    }

    /// Reorder all arrays by `order` (new index k holds old particle `order[k]`).
    pub fn permute(&mut self, order: &[usize]) {
        each_array!(self, |a| permute_in_place(a, order));
    }

    /// Total kinetic energy, translational plus rotational, J. Summed in
    /// particle-id order, so it does not depend on the storage order.
    pub fn kinetic_energy(&self) -> f64 {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_unstable_by_key(|&i| self.id[i]);
        order
            .iter()
            .map(|&i| {
                let m = self.mass[i];
                if self.inv_mass[i] == 0.0 {
                    return 0.0;
                }
                let inertia = 0.4 * m * self.radius[i] * self.radius[i];
                0.5 * m * self.v[i].norm_squared() + 0.5 * inertia * self.w[i].norm_squared()
            })
            .sum()
    }

    /// Largest radius, m (0 if empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }
}

/// Reorder `v` in place so that element `k` becomes old element
/// `order[k]` (`order` a permutation), by following the permutation's
/// cycles: no second copy of `v` (the particle arrays are 160 bytes per
/// particle, 12.8 MB at 80,000). Every per-particle array of a re-sort goes
/// through here.
pub fn permute_in_place<T: Copy>(v: &mut [T], order: &[usize]) {
    assert_eq!(v.len(), order.len(), "permute_in_place: length");
    let mut done = vec![false; order.len()];
    for start in 0..order.len() {
        if done[start] || order[start] == start {
            done[start] = true;
            continue;
        }
        let tmp = v[start];
        let mut j = start;
        loop {
            done[j] = true;
            let next = order[j];
            if next == start {
                v[j] = tmp;
                break;
            }
            v[j] = v[next];
            j = next;
        }
    }
}

#[cfg(test)]
mod permute_tests {
    use super::permute_in_place;

    /// The in-place reorder gives what a copy in the new order gives, for
    /// a permutation with fixed points, short and long cycles.
    #[test]
    fn permuted_in_place_matches_a_copy() {
        let n = 50;
        // A permutation: i -> (7 i + 3) mod 50 (7 and 50 coprime), with two
        // entries swapped back to make fixed points.
        let mut order: Vec<usize> = (0..n).map(|i| (7 * i + 3) % n).collect();
        let (a, b) = (order.iter().position(|&o| o == 10).unwrap(), 10);
        order.swap(a, b);
        let v: Vec<u32> = (0..n as u32).collect();
        let copy: Vec<u32> = order.iter().map(|&i| v[i]).collect();
        let mut w = v.clone();
        permute_in_place(&mut w, &order);
        assert_eq!(w, copy);
        assert_ne!(w, v);
    }
}
