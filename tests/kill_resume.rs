//! A run killed with SIGKILL mid-way and resumed from its last checkpoint
//! writes the same final particles and time series as the run never
//! stopped (byte for byte), and a torn file is never left behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_cfddem");

fn case_file(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("cases/pour.toml")).unwrap();
    let text = text
        .replace("duration = 0.15", "duration = 0.06")
        .replace("[output]", "[output]\nseries_interval = 0.001\ncheckpoint_interval = 0.005");
    assert!(
        text.contains("duration = 0.06") && text.contains("final_particles = true"),
        "pour case changed"
    );
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("case.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn sigkill_then_resume_gives_the_uninterrupted_answer() {
    let base = std::env::temp_dir().join(format!("cfddem_kill_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let case = case_file(&base);
    // The uninterrupted run.
    let whole = base.join("whole");
    let st = Command::new(BIN)
        .args(["run", case.to_str().unwrap(), "--quiet", "--out", whole.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    // The killed run: SIGKILL once a checkpoint exists, well before the end.
    let killed = base.join("killed");
    let mut child = Command::new(BIN)
        .args(["run", case.to_str().unwrap(), "--quiet", "--out", killed.to_str().unwrap()])
        .spawn()
        .unwrap();
    let cp = killed.join("checkpoint.bin");
    let t0 = Instant::now();
    while !cp.exists() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap(); // SIGKILL on Unix
    let st = child.wait().unwrap();
    assert!(!st.success(), "the run finished before it could be killed; lengthen the case");
    assert!(
        !killed.join("particles_final.csv").exists(),
        "killed before the end: no final particles yet"
    );
    // No torn temporary files count as outputs; the checkpoint is whole.
    let st = Command::new(BIN)
        .args(["resume", killed.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(st.success(), "resume failed");
    for f in ["particles_final.csv", "series.csv"] {
        assert_eq!(read(&whole.join(f)), read(&killed.join(f)), "{f} differs after kill and resume");
    }
    let _ = std::fs::remove_dir_all(&base);
}
