//! `cfddem run --duration`: a case runs for the simulated time given on the
//! command line instead of its own, a resumed run keeps that duration
//! (the checkpoint records it), `resume --duration` extends it, and an
//! impossible value is refused with a message naming the flag.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// One bead falling in a box (DEM only), 0.01 s in the case file.
const CASE: &str = r#"
[simulation]
duration = 0.01
[particles]
dt = 1e-5
gravity = [0.0, 0.0, -9.81]
contact = { model = "linear_spring_dashpot", k_n = 100.0, e_n = 0.9, e_t = 0.9, mu = 0.3 }
walls = [{ kind = "box", min = [0.0, 0.0, 0.0], max = [0.01, 0.01, 0.01] }]
[[particles.init]]
kind = "list"
particles = [{ x = [0.005, 0.005, 0.008], v = [0.0, 0.0, 0.0], d = 0.001 }]
[output]
checkpoint_interval = 0.0005
series_interval = 0.0001
"#;

fn setup(tag: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("cfddem_duration_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, CASE).unwrap();
    (case, dir.join("out"))
}

fn cfddem(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cfddem")).args(args).output().unwrap()
}

fn simulated_time(out: &Path) -> f64 {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    s["simulated_time"].as_f64().expect("simulated_time in summary.json")
}

#[test]
fn run_for_the_given_time_and_resume_keeps_it() {
    let (case, out) = setup("run");
    let (c, o) = (case.to_str().unwrap(), out.to_str().unwrap());
    let r = cfddem(&["run", c, "--out", o, "--duration", "0.002", "--quiet"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.contains("running 0.002 s of simulated time (--duration; the case says 0.01 s)"),
        "{err}"
    );
    let t = simulated_time(&out);
    assert!((t - 0.002).abs() < 1e-9, "ran to {t} s, not 0.002 s");
    // Resumed without --duration, the run stays at its 0.002 s (not the
    // case file's 0.01 s).
    let r = cfddem(&["resume", o, "--quiet"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let t = simulated_time(&out);
    assert!((t - 0.002).abs() < 1e-9, "resumed to {t} s, not 0.002 s");
    // resume --duration extends it, and the next resume keeps the new end.
    let r = cfddem(&["resume", o, "--duration", "0.003", "--quiet"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!((simulated_time(&out) - 0.003).abs() < 1e-9);
    let r = cfddem(&["resume", o, "--quiet"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!((simulated_time(&out) - 0.003).abs() < 1e-9);
}

#[test]
fn impossible_durations_are_refused_naming_the_flag() {
    let (case, out) = setup("bad");
    let (c, o) = (case.to_str().unwrap(), out.to_str().unwrap());
    for bad in ["-1", "0", "NaN", "inf", "1e5"] {
        let r = cfddem(&["run", c, "--out", o, &format!("--duration={bad}"), "--quiet"]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "--duration {bad}: {err}");
        assert!(
            err.contains("--duration"),
            "--duration {bad}: the message does not name the flag: {err}"
        );
        assert!(!out.join("summary.json").exists(), "--duration {bad} started a run");
    }
}
