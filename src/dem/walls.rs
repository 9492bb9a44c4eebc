//! Planar walls. A box is six planes facing inwards.

use crate::case::WallSpec;
use crate::closures::contact::Vec3;

/// A plane wall through `point` with unit `normal` into the domain; with an
/// extent, it acts only on particles whose centre lies inside the extent box
/// (a wall with a hole, or a finite patch).
#[derive(Debug, Clone, Copy)]
pub struct Wall {
    pub point: Vec3,
    /// Unit normal pointing into the domain.
    pub normal: Vec3,
    /// Axis-aligned box limiting where the wall acts, m.
    pub extent: Option<(Vec3, Vec3)>,
}

impl Wall {
    /// Signed distance of a point from the plane (positive inside), m.
    #[inline(always)]
    pub fn distance(&self, x: &Vec3) -> f64 {
        (x - self.point).dot(&self.normal)
    }

    /// Whether the wall acts on a particle centred at `x`.
    #[inline(always)]
    pub fn covers(&self, x: &Vec3) -> bool {
        match &self.extent {
            None => true,
            Some((lo, hi)) => (0..3).all(|d| x[d] >= lo[d] && x[d] <= hi[d]),
        }
    }
}

/// Walls from the case's specification.
pub fn build_walls(specs: &[WallSpec]) -> Vec<Wall> {
    let mut walls = Vec::new();
    for s in specs {
        match s {
            WallSpec::Plane {
                point,
                normal,
                extent_min,
                extent_max,
            } => {
                let n = Vec3::from(*normal);
                walls.push(Wall {
                    point: Vec3::from(*point),
                    normal: n / n.norm(),
                    extent: match (extent_min, extent_max) {
                        (Some(a), Some(b)) => Some((Vec3::from(*a), Vec3::from(*b))),
                        _ => None,
                    },
                });
            }
            WallSpec::Box { min, max } => {
                for d in 0..3 {
                    let mut n = Vec3::zeros();
                    n[d] = 1.0;
                    walls.push(Wall {
                        point: Vec3::from(*min),
                        normal: n,
                        extent: None,
                    });
                    walls.push(Wall {
                        point: Vec3::from(*max),
                        normal: -n,
                        extent: None,
                    });
                }
            }
        }
    }
    walls
}
