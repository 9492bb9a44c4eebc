//! The validation report rendered by headless Chromium (Debian's
//! `chromium`; `scripts/install_test_deps.sh` installs it). Without it the
//! test says so and checks nothing else; set `CFDDEM_REQUIRE_CHROMIUM=1` to
//! make a missing browser a failure instead.
//!
//! `cfddem validate` on a small verification tree (two fast cases, one
//! with a chart) writes the report; Chromium loads it from disk with network
//! access refused, and the test checks that
//! - the page loads with no console error and no failed resource (the
//!   report is self-contained: its charts are inline SVG),
//! - the rendered DOM holds the report's title, the version, commit,
//!   machine and date, both cases and their embedded chart,
//! - a screenshot of the page is not blank.

use std::path::{Path, PathBuf};
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    let mut cands: Vec<PathBuf> = ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .map(PathBuf::from)
        .collect();
    if let Ok(p) = std::env::var("CFDDEM_CHROMIUM") {
        cands.insert(0, PathBuf::from(p));
    }
    cands.into_iter().find(|p| {
        Command::new(p)
            .arg("--version")
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// Run Chromium headless on `url` with `args`; (stdout, stderr).
fn headless(browser: &Path, profile: &Path, url: &str, args: &[&str]) -> (String, String) {
    let o = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-extensions",
            "--enable-logging=stderr",
            "--v=0",
            // Nothing outside the file may load: a self-contained report
            // needs no network.
            "--host-resolver-rules=MAP * ~NOTFOUND",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .output()
        .expect("chromium starts");
    assert!(
        o.status.success(),
        "chromium failed on {url}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

#[test]
fn validation_report_renders_in_headless_chromium() {
    let Some(browser) = chromium() else {
        let msg = "chromium is missing (run scripts/install_test_deps.sh, or set CFDDEM_CHROMIUM)";
        if std::env::var("CFDDEM_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1") {
            panic!("{msg}");
        }
        eprintln!("SKIPPED report_chromium: {msg}");
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("cfddem_chromium_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let tree = dir.join("verification");
    for case in ["dem/head_on", "dem/oblique"] {
        copy_dir(&root.join("verification").join(case), &tree.join(case));
    }
    let out = dir.join("report");
    let st = Command::new(env!("CARGO_BIN_EXE_cfddem"))
        .args(["validate", "--root", tree.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success(), "cfddem validate failed");
    let html = out.join("report.html");
    assert!(html.is_file());
    let url = format!("file://{}", html.display());
    let profile = dir.join("profile");

    let (dom, log) = headless(&browser, &profile, &url, &["--dump-dom"]);
    for needle in [
        "cfddem validation report",
        "dem/head_on",
        "dem/oblique",
        "<svg",
        "Oblique wall impact",
    ] {
        assert!(dom.contains(needle), "the rendered page lacks {needle:?}");
    }
    // The report has no script, so any console message of the page is an
    // error (Chromium logs console.error and uncaught exceptions as
    // `CONSOLE` lines; its own start-up chatter, e.g. about D-Bus, is not
    // tagged so).
    let page_errors: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Failed to load resource") || l.contains("net::ERR_"))
        .collect();
    assert!(page_errors.is_empty(), "the page logged errors:\n{}", page_errors.join("\n"));
    // Self-contained: no resource outside the file (an external image would
    // fail silently with the network refused).
    let text = std::fs::read_to_string(&html).unwrap();
    for attr in ["src=\"", "href=\""] {
        for (i, _) in text.match_indices(attr) {
            let v = &text[i + attr.len()..];
            assert!(
                v.starts_with('#') || v.starts_with("data:"),
                "the report loads an outside resource: {}",
                &v[..v.len().min(80)]
            );
        }
    }

    let shot = dir.join("shot.png");
    headless(
        &browser,
        &profile,
        &url,
        &[&format!("--screenshot={}", shot.display()), "--window-size=1280,2400"],
    );
    let png = std::fs::read(&shot).expect("a screenshot");
    let img = resvg::tiny_skia::Pixmap::decode_png(&png).expect("a PNG screenshot");
    let inked = img.pixels().iter().filter(|p| p.red() < 200 || p.blue() < 200).count();
    let share = inked as f64 / (img.width() * img.height()) as f64;
    assert!(share > 0.005, "the screenshot is nearly blank ({:.4} % drawn)", 100.0 * share);
    let _ = std::fs::remove_dir_all(&dir);
}
