//! The ParaView files read back with the real VTK library (the `vtk`
//! Python package; `scripts/install_test_deps.sh` installs it into
//! `.venv-test/`). Without it the test says so and checks nothing else.
//! A short reduced-riser run with snapshots: every `.pvd` entry opens, the
//! gas images have 28 x 5 x 160 cells with the named arrays, the particle
//! files have one point per particle with the id, velocity, active flag and
//! the coupling's Re_p, k_mt and w_p, and the values match cfddem's own.

use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cands = vec![root.join(".venv-test/bin/python")];
    if let Ok(p) = std::env::var("CFDDEM_PYTHON") {
        cands.insert(0, PathBuf::from(p));
    }
    cands.push(PathBuf::from("python3"));
    cands.into_iter().find(|p| {
        Command::new(p)
            .args(["-c", "import vtk"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    })
}

#[test]
fn paraview_files_read_back_with_vtk() {
    let Some(py) = python() else {
        eprintln!(
            "SKIPPED vtk_readback: the VTK Python package is missing (run scripts/install_test_deps.sh, or set CFDDEM_PYTHON to a python with `vtk`)"
        );
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("cfddem_vtk_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("cases/riser_small.toml")).unwrap();
    let text = text
        .replace("duration = 0.15", "duration = 0.003")
        .replace("vtk_interval = 0.0", "vtk_interval = 0.001\nfinal_particles = true")
        .replace("series_interval = 0.005", "series_interval = 0.0005")
        .replace("[analysis]\nstart = 0.08", "[analysis]\nstart = 0.0");
    assert!(text.contains("final_particles = true"));
    let case = dir.join("case.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("run");
    let st = Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["run", case.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = Command::new(&py)
        .arg(root.join("tests/vtk/readback.py"))
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "readback.py failed: {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let gas = v["collections"]["gas.pvd"].as_array().unwrap();
    let parts = v["collections"]["particles.pvd"].as_array().unwrap();
    // Initial, 0.001, 0.002 s and the final state.
    assert_eq!(gas.len(), 4, "{gas:?}");
    assert_eq!(parts.len(), 4);
    let files = &v["files"];
    for e in gas {
        let f = &files[e[1].as_str().unwrap()];
        assert_eq!(f["cells"].as_u64(), Some(28 * 5 * 160));
        for name in ["pressure", "voidage", "ozone", "tracer"] {
            assert_eq!(f["cell_arrays"][name]["tuples"].as_u64(), Some(28 * 5 * 160), "{name}");
        }
        assert_eq!(f["cell_arrays"]["velocity"]["components"].as_u64(), Some(3));
    }
    // The final particles: count and positions against particles_final.csv.
    let csv = std::fs::read_to_string(out.join("particles_final.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let last = &files[parts.last().unwrap()[1].as_str().unwrap()];
    assert_eq!(last["points"].as_u64(), Some(rows.len() as u64));
    let sum: f64 = rows.iter().map(|r| r[1] + r[2] + r[3]).sum();
    let vsum = last["points_sum"].as_f64().unwrap();
    assert!((vsum - sum).abs() <= 1e-9 * sum.abs(), "positions: vtk {vsum} csv {sum}");
    for name in [
        "id",
        "velocity",
        "angular_velocity",
        "active",
        "radius",
        "re_p",
        "k_mt_ozone",
        "w_p_ozone",
    ] {
        assert!(last["point_arrays"][name].is_object(), "missing particle array {name}");
    }
    assert_eq!(last["point_arrays"]["velocity"]["components"].as_u64(), Some(3));
    // The analyses' time averages and map.
    let avg = &files["riser/averages.vti"];
    assert_eq!(avg["cells"].as_u64(), Some(28 * 5 * 160));
    assert_eq!(avg["cell_arrays"]["gas_velocity"]["components"].as_u64(), Some(3));
    assert_eq!(files["riser/kmt_map.vti"]["cells"].as_u64(), Some(28 * 160));
    let _ = std::fs::remove_dir_all(&dir);
}
