//! DEM verification checks.

use super::registry::CheckFn;

/// The DEM checks, by name.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    Vec::new()
}
