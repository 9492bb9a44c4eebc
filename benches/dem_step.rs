//! DEM step benches: (a) a dense bed, (b) a dilute fast suspension like a
//! riser, each at 20k and 80k particles, in a closed box with the riser's
//! cross-section (0.07 x 0.006 m), gravity, walls, dt = 5e-6 s.
//!
//! The states are made here, so the bench needs no files: the dense bed is a
//! simple-cubic lattice at spacing 0.999 d (every particle touches its six
//! neighbours, as in a packing); the dilute one a jittered lattice at solid
//! fraction 0.03 with velocities vz = 5 m/s + N(0, 1), vx, vy ~ N(0, 1) m/s.
//! `reference/liggghts/bench.sh` times the settled LIGGGHTS beds instead.

use cfddem::case::Case;
use cfddem::dem::Dem;
use cfddem::rng::Rng;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;

fn scene(n: usize, dense: bool) -> Dem {
    let d = 0.85e-3;
    let spacing = if dense {
        0.999 * d
    } else {
        d * (std::f64::consts::PI / 6.0 / 0.03f64).cbrt()
    };
    let per_layer = ((0.07 / spacing).floor() * (0.006 / spacing).floor()) as usize;
    let height = (n / per_layer + 2) as f64 * spacing + d;
    let jitter = if dense { 0.0 } else { 0.8 };
    let text = format!(
        r#"[simulation]
duration = 1.0
[particles]
dt = 5e-6
gravity = [0.0, 0.0, -9.81]
initial_overlap = 0.01
contact = {{ model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.96, e_t = 0.33, mu = 0.15 }}
wall_contact = {{ model = "linear_spring_dashpot", k_n = 1600.0, e_n = 0.86, e_t = 0.33, mu = 0.15 }}
[[particles.walls]]
kind = "box"
min = [0.0, 0.0, 0.0]
max = [0.07, 0.006, {height}]
[[particles.init]]
kind = "lattice"
min = [0.0, 0.0, 0.0]
max = [0.07, 0.006, {height}]
spacing = {spacing}
diameter = {d}
jitter = {jitter}
count = {n}
"#
    );
    let case = Case::from_toml(&text, Path::new(".")).expect("bench case");
    let mut dem = Dem::from_case(case.particles.as_ref().unwrap(), Path::new("."), 1).expect("bench scene");
    if !dense {
        let mut rng = Rng::new(3);
        for v in dem.particles.v.iter_mut() {
            *v = nalgebra::Vector3::new(rng.normal(), rng.normal(), 5.0 + rng.normal());
        }
    }
    dem
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("dem_step");
    g.sample_size(10);
    for (name, dense) in [("dense", true), ("dilute", false)] {
        for n in [20_000usize, 80_000] {
            let mut dem = scene(n, dense);
            // Let the state move off the lattice before timing.
            for _ in 0..20 {
                dem.step().unwrap();
            }
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| b.iter(|| dem.step().unwrap()));
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
