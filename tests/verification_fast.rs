//! The fast tier of the verification tree, as `cargo test` runs it: every
//! quantity of every fast case passes (or is a known, reported open item).

use cfddem::verify;
use std::path::Path;

fn run_area(area: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("verification");
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("verify");
    let cases = verify::discover(&root, Some(area), false).expect("verification tree readable");
    assert!(!cases.is_empty(), "no {area} cases found");
    let mut failures = Vec::new();
    let mut checked = 0;
    for c in &cases {
        for r in verify::run_case(c, &out, false) {
            checked += 1;
            if r.fails_run() {
                failures.push(format!(
                    "{} {}: value {} expected {} tol {} ({})",
                    r.case, r.quantity, r.value, r.expected, r.tolerance, r.reason
                ));
            }
        }
    }
    assert!(checked > 0);
    assert!(
        failures.is_empty(),
        "{} failing quantities:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn dem_fast_tier() {
    run_area("dem");
}
