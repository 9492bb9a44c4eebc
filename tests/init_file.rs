//! Initial particles from a file: a bed prepared by LIGGGHTS (its text dump,
//! `reference/liggghts/packing/final_dump.txt`, 20,000 settled beads) and a
//! bed written by an earlier cfddem run (`particles_final.csv`) load with
//! every id, position, velocity, spin and radius; a file with a missing
//! column is refused naming the key and the column.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A closed box of the riser cross-section with one file init; a settled
/// bed's contacts overlap, so up to 2 % of a radius is accepted.
fn case_with(path: &Path, extra: &str) -> String {
    format!(
        "[simulation]\nduration = 1e-5\n[particles]\ndt = 5e-6\ninitial_overlap = 0.02\ngravity = [0.0, 0.0, -9.81]\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.96, e_t = 0.33, mu = 0.15 }}\n\
         walls = [{{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [0.07, 0.006, 0.1] }}]\n\
         [[particles.init]]\nkind = \"file\"\npath = \"{}\"\n{extra}",
        path.display()
    )
}

fn load(text: &str) -> Simulation {
    Simulation::new(Case::from_toml(text, root()).unwrap()).unwrap()
}

#[test]
fn liggghts_dump_loads_every_particle() {
    let dump = root().join("reference/liggghts/packing/final_dump.txt");
    let sim = load(&case_with(&dump, ""));
    let p = &sim.dem.as_ref().unwrap().particles;
    assert_eq!(p.len(), 20_000, "NUMBER OF ATOMS in the dump");
    // The dump's first atom, as LIGGGHTS wrote it.
    let text = std::fs::read_to_string(&dump).unwrap();
    let line = text.lines().skip_while(|l| !l.starts_with("ITEM: ATOMS")).nth(1).unwrap();
    let f: Vec<f64> = line.split_whitespace().map(|s| s.parse().unwrap()).collect();
    let i = p.id.iter().position(|&id| id == f[0] as u64).expect("id 1 loaded");
    for d in 0..3 {
        assert_eq!(p.x[i][d], f[1 + d], "x[{d}]");
        assert_eq!(p.v[i][d], f[4 + d], "v[{d}]");
        assert_eq!(p.w[i][d], f[7 + d], "omega[{d}]");
    }
    assert_eq!(p.radius[i], f[10]);
}

#[test]
fn final_particles_of_a_run_restart_a_bed() {
    let dir = std::env::temp_dir().join(format!("cfddem_initfile_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // 2 ms of the built-in pour, which writes its final particles.
    let text = std::fs::read_to_string(root().join("cases/pour.toml"))
        .unwrap()
        .replacen("duration = 0.15", "duration = 0.002", 1);
    assert!(text.contains("duration = 0.002") && text.contains("final_particles = true"));
    let case = dir.join("pour.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("out");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["run", case.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    let csv = out.join("particles_final.csv");
    let written = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = written
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|s| s.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2000);
    let sim = load(&case_with(&csv, ""));
    let p = &sim.dem.as_ref().unwrap().particles;
    assert_eq!(p.len(), rows.len());
    for r in &rows {
        let i = p.id.iter().position(|&id| id == r[0] as u64).expect("every id");
        for d in 0..3 {
            assert_eq!((p.x[i][d], p.v[i][d], p.w[i][d]), (r[1 + d], r[4 + d], r[7 + d]));
        }
        assert_eq!(p.radius[i], r[10]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_without_positions_is_refused_with_the_key() {
    let dir = std::env::temp_dir().join(format!("cfddem_initbad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "id,x,y,radius\n1,0.01,0.003,0.0004\n").unwrap();
    let err = Case::from_toml(&case_with(&bad, ""), root())
        .and_then(|c| {
            Simulation::new(c)
                .map(|_| ())
                .map_err(|e| cfddem::case::CaseError::new("simulation", e.to_string()))
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains("particles.init[0].path"), "{err}");
    assert!(err.contains("missing column \"z\""), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
