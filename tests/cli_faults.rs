//! Faults mid-run through `cfddem run`: the run stops with a message naming
//! the stage, the particle or cell and the time, writes the failed state to
//! `checkpoint_at_error.bin` (keeping `checkpoint.bin` the last good one),
//! writes its outputs so far, and exits non-zero.
//! - a runaway overlap: two soft beads driven together too fast (DEM only);
//! - the CFL limit: the reduced riser with `cfl_max` below its first step's
//!   CFL number.

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(tag: &str, text: &str) -> (i32, String, PathBuf) {
    let dir = std::env::temp_dir().join(format!("cfddem_fault_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["run", case.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into(), out)
}

fn summary_error(out: &Path) -> String {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    s["error"].as_str().unwrap_or_default().to_string()
}

#[test]
fn runaway_overlap_stops_with_the_particles_and_keeps_the_outputs() {
    let text = r#"
[simulation]
duration = 0.01
[particles]
dt = 1e-5
max_overlap = 0.1
contact = { model = "linear_spring_dashpot", k_n = 10.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }
walls = [{ kind = "box", min = [0.0, 0.0, 0.0], max = [0.01, 0.01, 0.01] }]
[[particles.init]]
kind = "list"
particles = [
  { x = [0.003, 0.005, 0.005], v = [0.5, 0.0, 0.0], d = 0.001 },
  { x = [0.007, 0.005, 0.005], v = [-0.5, 0.0, 0.0], d = 0.001 },
]
[output]
checkpoint_interval = 0.0005
series_interval = 0.0001
"#;
    let (code, err, out) = run("overlap", text);
    assert_eq!(code, 1, "{err}");
    let line = err.lines().find(|l| l.starts_with("run stopped:")).expect("a stop message");
    for part in ["DEM contacts", "t = 3.06", "particle 0 overlaps particle 1", "limit 0.1"] {
        assert!(line.contains(part), "the message lacks {part:?}: {line}");
    }
    assert!(summary_error(&out).contains("overlaps"));
    // The series up to the fault: the beads approach at 1 m/s from 3 mm
    // apart (2 mm gap), so they meet at 2 ms and the fault comes after.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let last_t: f64 = series.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(last_t > 2.5e-3, "the series reaches the fault: {last_t}");
    for f in ["checkpoint.bin", "checkpoint_at_error.bin", "vtk/particles.pvd"] {
        assert!(out.join(f).is_file(), "{f} written");
    }
    // checkpoint.bin is the last good state: resuming it fails again at the
    // same time, from before the fault.
    let o = Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["resume", out.to_str().unwrap()])
        .output()
        .unwrap();
    let again = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        again.lines().any(|l| l.starts_with("run stopped:") && l.contains("t = 3.06")),
        "{again}"
    );
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

#[test]
fn cfl_limit_stops_with_the_cell_and_time() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("cases/riser_small.toml")).unwrap();
    assert!(text.contains("cfl_max = 3.0"));
    let text = text
        .replacen("duration = 0.15", "duration = 0.002", 1)
        .replacen("cfl_max = 3.0", "cfl_max = 0.6", 1);
    let (code, err, out) = run("cfl", &text);
    assert_eq!(code, 1, "{err}");
    let line = err.lines().find(|l| l.starts_with("run stopped:")).expect("a stop message");
    for part in [
        "gas step 1",
        "t = 5.0",
        "stage `cfl`",
        "cell (",
        "exceeds the limit 0.6",
        "reduce gas.dt",
    ] {
        assert!(line.contains(part), "the message lacks {part:?}: {line}");
    }
    assert!(summary_error(&out).contains("CFL"));
    assert!(out.join("checkpoint_at_error.bin").is_file());
    assert!(out.join("riser/analysis.json").is_file(), "the analyses of what ran are written");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}
