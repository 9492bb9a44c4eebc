//! The fast tier of `verification/coupling/`: every case passes its expected.toml.
//! `COUPLING_CHECK=<name>` runs one check and prints what it measured.

mod common;

#[test]
fn coupling_verification_fast_tier() {
    common::fast_tier("coupling", "COUPLING", false);
}
