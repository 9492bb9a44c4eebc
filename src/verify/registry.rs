//! Name -> check function. Each area adds its checks here.

use super::{CheckContext, CheckOutput};

/// A registered check.
pub type CheckFn = fn(&CheckContext) -> Result<CheckOutput, String>;

/// All checks, by the name used in `expected.toml`.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    let mut v: Vec<(&'static str, CheckFn)> = Vec::new();
    v.extend(crate::verify::dem::checks());
    v.extend(crate::verify::gas::checks());
    v.extend(crate::verify::coupling::checks());
    v.extend(crate::verify::riser::checks());
    v.extend(crate::verify::stability::checks());
    // Issue 7: stability maps and work–precision studies.
    v.extend(crate::verify::stability_coupling::checks());
    v.extend(crate::verify::stability_gas::checks());
    v.extend(crate::verify::wp_dem::checks());
    v.extend(crate::verify::wp_riser::checks());
    v
}

/// Run the check called `name`.
pub fn run(name: &str, ctx: &CheckContext) -> Result<CheckOutput, String> {
    let all = checks();
    match all.iter().find(|(n, _)| *n == name) {
        Some((_, f)) => f(ctx),
        None => Err(format!(
            "unknown check {name:?}; registered: {}",
            all.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
        )),
    }
}
