//! The fast tier of `verification/stability/`: every case passes its
//! expected.toml, or fails as a known open item named there.
//! `STABILITY_CHECK=<name>` runs one check and prints what it measured.

mod common;

#[test]
fn stability_verification_fast_tier() {
    common::fast_tier("stability", "STABILITY", true);
}
