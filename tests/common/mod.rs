//! Shared by the per-area fast-tier tests.

use cfddem::verify::{discover, registry, run_case, CheckContext};
use std::path::Path;

/// Run the fast tier of `area`: every quantity must pass; with `allow_open`
/// a known, reported shortfall (`open` in expected.toml) is printed and
/// does not fail.
/// With `<PREFIX>_CHECK=<name>` only that check runs and prints what it
/// measured (`<PREFIX>_FULL` for its full-tier variant); `<PREFIX>_CASE`
/// narrows the cases by name.
pub fn fast_tier(area: &str, prefix: &str, allow_open: bool) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("verification");
    let out = std::env::temp_dir().join(format!("cfddem_{area}_verify"));
    if let Ok(name) = std::env::var(format!("{prefix}_CHECK")) {
        let ctx = CheckContext {
            dir: &root,
            out: &out,
            full: std::env::var(format!("{prefix}_FULL")).is_ok(),
        };
        let t0 = std::time::Instant::now();
        let o = registry::run(&name, &ctx).expect("check runs");
        for m in &o.measured {
            println!("{name}: {} = {:.6e} (expected {:?})", m.quantity, m.value, m.expected);
        }
        println!("{name}: {:.2} s", t0.elapsed().as_secs_f64());
        return;
    }
    let filter = std::env::var(format!("{prefix}_CASE")).unwrap_or_else(|_| area.into());
    let cases = discover(&root, Some(&filter), false).expect("verification tree");
    assert!(!cases.is_empty());
    let mut failed = Vec::new();
    for case in &cases {
        for r in run_case(case, &out, false) {
            println!(
                "{} {}: {:.4e} vs {:.4e} ({:?} {:?} tol {:e}) {} [{:.1} s]",
                r.case,
                r.quantity,
                r.value,
                r.expected,
                r.kind,
                r.compare,
                r.tolerance,
                if r.pass { "ok" } else { "FAIL" },
                r.case_seconds
            );
            if if allow_open { r.fails_run() } else { !r.pass } {
                failed.push(format!("{} {}: {}", r.case, r.quantity, r.reason));
            }
        }
    }
    assert!(failed.is_empty(), "failed: {failed:#?}");
}
