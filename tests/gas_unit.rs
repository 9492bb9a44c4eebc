//! Gas-phase unit tests: the CFL error, determinism across thread counts,
//! boundedness of the species.

use cfddem::gas::{Gas, GasErrorKind, GasParams};
use cfddem::grid::{Boundaries, Grid, Patch, PatchKind, Side, SideBc, Wall};

fn column(n: [usize; 3], ext: [f64; 3], u_in: f64, dt: f64) -> Gas {
    let g = Grid::new(n, ext, [0.0; 3]);
    let patches = vec![
        Patch {
            name: "inlet".into(),
            side: Side::ZLo,
            lo: [0.0, 0.0],
            hi: [ext[0], ext[1]],
            kind: PatchKind::Inflow {
                velocity: u_in,
                species: vec![1.0],
                superficial: false,
            },
        },
        Patch {
            name: "outlet".into(),
            side: Side::XLo,
            lo: [0.0, 0.8 * ext[2]],
            hi: [ext[1], ext[2]],
            kind: PatchKind::Outflow { pressure: 0.0 },
        },
    ];
    let bc = Boundaries::new(&g, [SideBc::Wall(Wall::NoSlip); 6], patches).unwrap();
    let params = GasParams {
        dt,
        gravity: [0.0, 0.0, -9.81],
        ..Default::default()
    };
    let mut gas = Gas::new(g.clone(), bc, params, vec![("a".into(), 2e-5, 0.0)]);
    g.for_each_cell(|i, j, k, c| {
        let x = g.cell_centre(i, j, k);
        gas.eps[c] = 0.8 + 0.15 * (60.0 * x[0]).sin() * (20.0 * x[2]).cos();
        gas.drag_coef[2][c] = 1e4 * (1.0 - gas.eps[c]);
    });
    gas.eps_next.copy_from_slice(&gas.eps);
    gas
}

#[test]
fn cfl_limit_is_a_clear_error() {
    // 5 m/s through 2.5 mm cells with dt = 1e-3 s: CFL 2.
    let mut gas = column([4, 2, 20], [0.01, 0.005, 0.05], 5.0, 1e-3);
    let e = gas.step().unwrap_err();
    assert!(matches!(e.kind, GasErrorKind::Cfl { .. }), "{e}");
    assert_eq!(e.stage, "cfl");
    assert!(e.cell.is_some());
    let msg = e.to_string();
    assert!(msg.contains("CFL number") && msg.contains("gas.dt"), "{msg}");
}

#[test]
fn bit_identical_for_any_thread_count_and_bounded_species() {
    // Large enough (33 600 cells) for the parallel paths of linsolve.
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut gas = column([28, 5, 240], [0.07, 0.0125, 0.6], 5.0, 5e-5);
            for _ in 0..3 {
                gas.step().unwrap();
            }
            gas
        })
    };
    let a = run(1);
    let b = run(2);
    for d in 0..3 {
        assert!(
            a.u[d].iter().zip(&b.u[d]).all(|(x, y)| x.to_bits() == y.to_bits()),
            "u[{d}] differs"
        );
    }
    assert!(a.p.iter().zip(&b.p).all(|(x, y)| x.to_bits() == y.to_bits()), "p differs");
    let w = &a.species[0].w;
    let g = &a.grid;
    g.for_each_cell(|_, _, _, c| assert!((0.0..=1.0).contains(&w[c])));
}

/// CPU seconds of this process (user + system), from /proc (Linux).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// CPU time per riser gas step (run with `--ignored --nocapture`,
/// `RAYON_NUM_THREADS=1` for one core): wall time is meaningless on a shared machine.
#[test]
#[ignore]
fn riser_step_cpu_time() {
    let mut gas = column([28, 5, 628], [0.07, 0.0125, 1.57], 5.0, 5e-5);
    for _ in 0..5 {
        gas.step().unwrap();
    }
    let n = 20;
    let (c0, t0) = (cpu_seconds(), std::time::Instant::now());
    let mut its = 0;
    for _ in 0..n {
        its += gas.step().unwrap().pressure.iterations;
    }
    let cpu = (cpu_seconds() - c0) / n as f64;
    let wall = t0.elapsed().as_secs_f64() / n as f64;
    println!(
        "riser gas step: {:.1} ms CPU, {:.1} ms wall, {:.1} pressure iterations per step",
        1e3 * cpu,
        1e3 * wall,
        its as f64 / n as f64
    );
}

/// A superficial inflow velocity gives the same volume flow whatever the
/// voidage next to the inlet: the face velocity is U / eps.
#[test]
fn superficial_inflow_sets_the_volume_flow() {
    let text = r#"
[simulation]
duration = 1e-3
[gas]
cells = [3, 2, 6]
extent = [0.03, 0.02, 0.06]
rho = 1.2
mu = 2e-5
dt = 1e-4
voidage = { initial = 0.4, frozen = true }
[[gas.patches]]
kind = "inflow"
name = "inlet"
side = "z_lo"
lo = [0.0, 0.0]
hi = [0.03, 0.02]
superficial_velocity = 0.2
[[gas.patches]]
kind = "outflow"
name = "outlet"
side = "z_hi"
lo = [0.0, 0.0]
hi = [0.03, 0.02]
pressure = 0.0
"#;
    let case = cfddem::case::Case::from_toml(text, std::path::Path::new(".")).unwrap();
    let mut gas = cfddem::gas::Gas::from_section(case.gas.as_ref().unwrap()).unwrap();
    for _ in 0..3 {
        gas.step().unwrap();
    }
    let g = gas.grid.clone();
    let mut out = 0.0;
    for j in 0..2 {
        for i in 0..3 {
            let f = g.idx(i, j, 0);
            assert!((gas.u[2][f] - 0.5).abs() < 1e-12, "inlet face velocity {}", gas.u[2][f]);
            out += 0.4 * gas.u[2][g.idx(i, j, 6)];
        }
    }
    // The mean superficial velocity through the outlet: the same 0.2 m/s
    // (the profile across it is not flat: the side walls are no-slip).
    assert!((out / 6.0 - 0.2).abs() < 1e-9, "outlet superficial {}", out / 6.0);
}
