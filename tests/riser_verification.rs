//! The fast tier of `verification/riser/`: every case passes its expected.toml.
//! `RISER_CHECK=<name>` runs one check and prints what it measured.

mod common;

#[test]
fn riser_verification_fast_tier() {
    common::fast_tier("riser", "RISER", false);
}
