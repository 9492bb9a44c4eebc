//! The wall springs' sparse layout (`cfddem::dem::wall_springs`): the walls
//! a particle may touch get a slot at each build, and a window that reaches
//! past what the layout allows for relayouts it. Neither may change a bit of
//! the result, and every wall acts however many there are.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

fn sim(text: &str) -> Simulation {
    Simulation::new(Case::from_toml(text, Path::new(".")).expect("case parses")).expect("simulation builds")
}

/// Beads of 0.85 mm thrown fast and obliquely into the corner of a floor
/// and a side wall, sliding and rolling there (tangential springs in use),
/// with a neighbour skin of `skin` diameters.
fn corner(skin: f64) -> String {
    format!(
        r#"
[simulation]
duration = 0.004
[particles]
dt = 1e-6
skin = {skin}
sort_interval = 700
gravity = [0.0, 0.0, -9.81]
contact = {{ model = "linear_spring_dashpot", k_n = 20000.0, e_n = 0.9, e_t = 0.5, mu = 0.3 }}
[[particles.walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[[particles.walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
[[particles.init]]
kind = "list"
particles = [
  {{ x = [0.002, 0.0, 0.0015], v = [-3.0, 0.5, -4.0], w = [0.0, 200.0, 0.0], d = 0.85e-3 }},
  {{ x = [0.004, 0.001, 0.0030], v = [-4.0, 0.0, -5.0], d = 0.85e-3 }},
  {{ x = [0.003, -0.001, 0.0008], v = [-2.5, 0.2, -1.0], w = [50.0, 0.0, -80.0], d = 0.85e-3 }},
]
"#
    )
}

/// Positions, velocities and spins, bit for bit, by particle id.
fn state(s: &Simulation) -> Vec<(u64, [u64; 9])> {
    let p = &s.dem.as_ref().unwrap().particles;
    let mut v: Vec<(u64, [u64; 9])> = (0..p.len())
        .map(|i| {
            let b = [p.x[i], p.v[i], p.w[i]];
            let mut out = [0u64; 9];
            for (k, c) in b.iter().flat_map(|v| v.iter()).enumerate() {
                out[k] = c.to_bits();
            }
            (p.id[i], out)
        })
        .collect();
    v.sort_unstable_by_key(|e| e.0);
    v
}

/// With a skin of 0.005 diameters (4.3e-6 m) the window of a 5 m/s bead
/// (2.5e-6 m past its surface at dt = 1e-6 s) reaches past half the skin,
/// and the forces relayout the wall springs; with half a diameter it never
/// does. The runs agree to the bit, and the beads did meet both walls.
#[test]
fn a_window_past_the_layout_relayouts_without_changing_a_bit() {
    let mut small = sim(&corner(0.005));
    let mut large = sim(&corner(0.5));
    let mut relayouts = 0;
    let mut wall_contacts = 0;
    while small.time < 0.004 - 1e-12 {
        small.step().expect("step");
        large.step().expect("step");
        let d = small.dem.as_ref().unwrap();
        if d.wall_springs.reach() > 0.5 * d.list.skin {
            relayouts += 1;
        }
        wall_contacts += d.last.wall.contacts;
    }
    assert!(relayouts > 0, "the small skin never needed a relayout");
    assert!(
        wall_contacts > 100,
        "the beads hardly touched the walls ({wall_contacts} contact-steps)"
    );
    let reach_large = large.dem.as_ref().unwrap().wall_springs.reach();
    assert!(
        reach_large <= 0.5 * large.dem.as_ref().unwrap().list.skin,
        "the large skin relayouted"
    );
    assert_eq!(state(&small), state(&large), "the relayouts changed the result");
}

/// A bead dropped onto a floor that is the 70th wall of the case (69 planes
/// far below it first): it must bounce off it, as it does off the floor
/// alone, bit for bit.
#[test]
fn the_seventieth_wall_acts() {
    let case = |extra: usize| {
        let mut walls = String::new();
        for k in 0..extra {
            walls += &format!(
                "[[particles.walls]]\nkind = \"plane\"\npoint = [0.0, 0.0, {}]\nnormal = [0.0, 0.0, 1.0]\n",
                -1.0 - k as f64
            );
        }
        format!(
            r#"
[simulation]
duration = 0.06
[particles]
dt = 2e-6
gravity = [0.0, 0.0, -9.81]
contact = {{ model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.86, e_t = 0.33, mu = 0.15 }}
{walls}
[[particles.walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[[particles.init]]
kind = "list"
particles = [ {{ x = [0.0, 0.0, 0.005], v = [0.1, 0.0, 0.0], d = 0.85e-3 }} ]
"#
        )
    };
    let mut many = sim(&case(69));
    let mut one = sim(&case(0));
    assert_eq!(many.dem.as_ref().unwrap().walls.len(), 70);
    let mut lowest = f64::INFINITY;
    while many.time < 0.06 - 1e-12 {
        many.step().expect("step");
        one.step().expect("step");
        lowest = lowest.min(many.dem.as_ref().unwrap().particles.x[0].z);
    }
    // It fell 4.6 mm in 30 ms and bounced: never through the floor.
    assert!(lowest > 0.0 && lowest < 0.425e-3, "lowest centre {lowest} m");
    assert!(many.dem.as_ref().unwrap().particles.v[0].z != 0.0);
    assert_eq!(state(&many), state(&one), "the 69 far walls changed the bounce");
}
