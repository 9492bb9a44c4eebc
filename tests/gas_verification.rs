//! The fast tier of `verification/gas/`: every case passes its expected.toml.
//! `GAS_CHECK=<name>` runs one check and prints what it measured.

mod common;

#[test]
fn gas_verification_fast_tier() {
    common::fast_tier("gas", "GAS", false);
}
