//! Pure correlations: functions of a small `Copy` input, no particles, no grids.
//!
//! - [`contact`]: soft-sphere contact laws (MODEL.md section 6);
//! - [`drag`]: gas–particle drag laws (MODEL.md section 3);
//! - [`mass_transfer`]: particle Sherwood-number correlations (MODEL.md section 4);
//! - [`math`]: `exp` and `ln` over vector lanes, for the laws' powers.

pub mod contact;
pub mod drag;
pub mod mass_transfer;
pub mod math;
