//! `cfddem run` away from a terminal: the progress degrades to log lines
//! (simulated time, percentage, steps per second, particle count, ETA) and
//! the run ends with the stage-timer table and a one-line summary; the same
//! stages are in `summary.json`. A 2 ms cut of the built-in pour (400 DEM
//! steps) and of the reduced riser (40 gas steps, pressure iterations on
//! the line, every analysis chart written as SVG and PNG).

use std::path::Path;
use std::process::Command;

/// Run a case; its stderr, `summary.json` and the files of `OUT/riser/`.
fn run(case_text: &str, tag: &str) -> (String, serde_json::Value, Vec<String>) {
    let dir = std::env::temp_dir().join(format!("cfddem_progress_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, case_text).unwrap();
    let out = dir.join("out");
    // stderr is a pipe here, not a terminal.
    let o = Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["run", case.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{tag}: {err}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let riser: Vec<String> = std::fs::read_dir(out.join("riser"))
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .collect()
        })
        .unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    (err, summary, riser)
}

fn cut(file: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
    assert!(text.contains(from), "{file} no longer holds {from:?}");
    text.replacen(from, to, 1)
}

/// The progress lines of a log: no carriage returns, each a full line.
fn progress_lines(err: &str) -> Vec<&str> {
    assert!(!err.contains('\r'), "a log gets whole lines, not a redrawn one");
    err.lines().filter(|l| l.starts_with("t = ")).collect()
}

#[test]
fn pour_logs_progress_and_stage_timers() {
    let (err, summary, _) = run(&cut("cases/pour.toml", "duration = 0.15", "duration = 0.002"), "pour");
    let lines = progress_lines(&err);
    assert!(!lines.is_empty(), "no progress line in:\n{err}");
    let last = lines.last().unwrap();
    for part in ["100.0 %", "steps/s", "2000 particles", "ETA 0 s", "elapsed"] {
        assert!(last.contains(part), "the last progress line lacks {part:?}: {last}");
    }
    for stage in ["stage", "contacts", "neighbour", "integration"] {
        assert!(err.contains(stage), "the timer table lacks {stage:?}:\n{err}");
    }
    assert!(err.contains("400 DEM steps"), "the summary line:\n{err}");
    assert_eq!(summary["dem_steps"], 400);
    assert!(summary["stages"].to_string().contains("contacts"));
    assert!(summary["particle_steps_per_second"].as_f64().unwrap() > 0.0);
}

#[test]
fn riser_progress_shows_pressure_iterations() {
    let text = cut("cases/riser_small.toml", "duration = 0.15", "duration = 0.002");
    let (err, summary, riser) = run(&text, "riser");
    let last = *progress_lines(&err).last().expect("progress lines");
    assert!(last.contains("p-its "), "the riser's line names the pressure iterations: {last}");
    assert!(last.contains("100.0 %"));
    assert_eq!(summary["gas_steps"], 40);
    assert!(summary["pressure_iterations_per_step"].as_f64().unwrap() >= 1.0);
    assert!(err.contains("40 gas steps"));
    // Every analysis chart as SVG and PNG.
    let svgs: Vec<&String> = riser.iter().filter(|f| f.ends_with(".svg")).collect();
    assert!(svgs.len() >= 10, "the riser charts: {riser:?}");
    for svg in svgs {
        let png = svg.replace(".svg", ".png");
        assert!(riser.contains(&png), "{svg} has no {png}");
    }
    assert!(riser.iter().any(|f| f == "k_ov_fit.png"));
}
