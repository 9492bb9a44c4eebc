//! Continuous insertion and outlets (the riser's solids feed and exit):
//! exact solids count, no overlap at insertion, deferral when the insertion
//! box is full, and bad input named by key.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

/// A 10 x 10 x 30 mm box without a floor: 1 mm beads fed near the top fall
/// out of the bottom into an outlet.
fn falling(rate: f64, box_z: (f64, f64), duration: f64) -> String {
    format!(
        r#"
[simulation]
duration = {duration}
seed = 7
[particles]
dt = 8e-6
gravity = [0.0, 0.0, -9.81]
contact = {{ model = "linear_spring_dashpot", k_n = 1000.0, e_n = 0.9, e_t = 0.9, mu = 0.3 }}
walls = [
  {{ kind = "plane", point = [0.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }},
  {{ kind = "plane", point = [0.01, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }},
  {{ kind = "plane", point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0] }},
  {{ kind = "plane", point = [0.0, 0.01, 0.0], normal = [0.0, -1.0, 0.0] }},
]
[particles.insertion]
mass_rate = {rate}
min = [0.0005, 0.0005, {z0}]
max = [0.0095, 0.0095, {z1}]
diameter = 0.001
velocity = [0.0, 0.0, -0.5]
[[particles.outlets]]
name = "bottom"
min = [-1.0, -1.0, -1.0]
max = [1.0, 1.0, 0.0]
"#,
        z0 = box_z.0,
        z1 = box_z.1
    )
}

fn sim(text: &str) -> Simulation {
    Simulation::new(Case::from_toml(text, Path::new(".")).expect("case parses")).expect("simulation builds")
}

/// Glass of 1 mm: m_p = 2500 pi/6 1e-9 kg. At 1000 particles/s for 0.2 s,
/// the accumulator inserts exactly floor(200) +- 1 particles (the last
/// fraction of a step may still be owed), none overlapping, and the count
/// closes exactly: initial + inserted = removed + held.
#[test]
fn fed_particles_are_counted_exactly() {
    let mp = 2500.0 * std::f64::consts::PI / 6.0 * 1e-9;
    let mut s = sim(&falling(1000.0 * mp, (0.025, 0.029), 0.2));
    let mut min_gap = f64::INFINITY;
    let dt = s.dt();
    for _ in 0..(0.2 / dt).round() as usize {
        let before = s.dem.as_ref().unwrap().particles.len();
        s.step().expect("step");
        let d = s.dem.as_ref().unwrap();
        // Gaps of the newest particles right after insertion.
        let p = &d.particles;
        for i in before.min(p.len())..p.len() {
            for j in 0..p.len() {
                if i != j {
                    min_gap = min_gap.min((p.x[i] - p.x[j]).norm() - p.radius[i] - p.radius[j]);
                }
            }
        }
    }
    let b = s.dem.as_ref().unwrap().solids_budget();
    println!("{b:?}, min gap {min_gap:e} m, t = {} s", s.time);
    assert!((b.inserted as i64 - 200).abs() <= 1, "inserted {}", b.inserted);
    assert_eq!(b.imbalance, 0, "{b:?}");
    assert_eq!(b.initial + b.inserted, b.removed[0].1 + b.held, "{b:?}");
    // Free fall from z = 25 mm at 0.5 m/s: out after about 52 ms; most are out.
    assert!(b.removed[0].1 > 100, "{b:?}");
    let mass = b.inserted_mass - b.removed_mass - b.held_mass;
    assert!(mass.abs() < 1e-12 * b.inserted_mass, "mass imbalance {mass:e} kg");
    assert!(min_gap >= -1e-15, "a new particle overlapped another: gap {min_gap:e} m");
    assert_eq!(b.deferred, 0);
}

/// A box one particle thick with room for a handful: a high rate is
/// deferred, counted and warned about, and nothing overlaps.
#[test]
fn a_full_insertion_box_defers_and_warns() {
    let mp = 2500.0 * std::f64::consts::PI / 6.0 * 1e-9;
    let mut s = sim(&falling(1e6 * mp, (0.025, 0.025), 2e-4));
    for _ in 0..10 {
        s.step().expect("step");
    }
    let d = s.dem.as_ref().unwrap();
    let ins = d.inserter.as_ref().unwrap();
    assert!(ins.deferred > 0, "nothing deferred");
    assert!(ins.warning.as_deref().unwrap_or("").contains("deferred"), "{:?}", ins.warning);
    // A 9 x 9 mm plane holds at most 81 beads of 1 mm without overlap.
    assert!(d.particles.len() <= 81, "{}", d.particles.len());
    assert_eq!(d.solids_budget().imbalance, 0);
}

/// Bad insertion and outlet settings name their key.
#[test]
fn bad_insertion_and_outlets_are_named() {
    let base = falling(1e-4, (0.025, 0.029), 0.01);
    let cases = [
        (
            base.replace("mass_rate = 0.0001", "mass_rate = -1.0"),
            "particles.insertion.mass_rate",
        ),
        (base.replace("diameter = 0.001", "diameter = 1.0e3"), "particles.insertion.diameter"),
        (
            base.replace("max = [0.0095, 0.0095, 0.029]", "max = [0.0095, 0.0095, 0.02]"),
            "particles.insertion.max",
        ),
        (
            base.replace("max = [1.0, 1.0, 0.0]", "max = [1.0, 1.0, -2.0]"),
            "particles.outlets[0].max",
        ),
        (
            base.replace("diameter = 0.001\n", "diameter = 0.001\nmaterial = \"steel\"\n"),
            "particles.insertion.material",
        ),
    ];
    for (text, key) in cases {
        let e = Case::from_toml(&text, Path::new(".")).expect_err(key);
        assert_eq!(e.key, key, "{e}");
    }
}
