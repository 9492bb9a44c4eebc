//! Pure correlations: functions of a small `Copy` input, no particles, no grids.

pub mod contact;
