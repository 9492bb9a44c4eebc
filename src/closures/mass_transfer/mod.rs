//! Particle–gas mass transfer: Sherwood-number correlations (MODEL.md section 4).
//!
//! Every law returns `Sh = k_mt d / D_AB` from a [`MassTransferInput`]; the
//! coupling stage forms `k_mt = Sh D_AB / d` (m/s). The Reynolds number is the
//! drag's, `Re = eps rho |u - v| d / mu` (superficial slip); single-sphere
//! correlations use `Re_s = Re / eps` (the interstitial slip), as their papers
//! do. [`MassTransferModel`] is the registry a case names
//! (`mass_transfer = { model = "gunn1978" }`); the coupling stage matches on it
//! once per stage and runs a generic kernel.

use serde::Deserialize;

pub mod froessling1938;
pub mod gunn1978;
pub mod ranz_marshall1952;

pub use froessling1938::Froessling1938;
pub use gunn1978::Gunn1978;
pub use ranz_marshall1952::RanzMarshall1952;

pub use crate::closures::drag::LANES;

/// What a Sherwood correlation needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassTransferInput {
    /// Gas volume fraction at the particle, (0, 1].
    pub eps: f64,
    /// `eps rho |u - v| d / mu`, >= 0.
    pub re: f64,
    /// `Sc^(1/3)`, the cube root of the Schmidt number `mu / (rho D_AB)`:
    /// the one power of it the laws use, formed once per species (its
    /// `cbrt` per particle was 2 % of the coupling's instructions).
    pub sc_cbrt: f64,
}

/// A Sherwood-number correlation.
pub trait MassTransferLaw: Copy + Send + Sync {
    /// `Sh = k_mt d / D_AB`, dimensionless.
    fn sh(&self, i: MassTransferInput) -> f64;

    /// `Sh` of [`LANES`] particles at once (one `Sc^(1/3)`), lane `l` bit
    /// for bit `sh` of that lane, as [`crate::closures::drag::DragLaw::f_lanes`].
    #[inline(always)]
    fn sh_lanes(&self, eps: [f64; LANES], re: [f64; LANES], sc_cbrt: f64) -> [f64; LANES] {
        std::array::from_fn(|l| {
            self.sh(MassTransferInput {
                eps: eps[l],
                re: re[l],
                sc_cbrt,
            })
        })
    }
}

/// The mass-transfer laws a case can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum MassTransferModel {
    /// Gunn (1978): fixed and fluidised beds, the reference.
    #[default]
    Gunn1978,
    /// Frössling (1938): a single sphere.
    Froessling1938,
    /// Ranz & Marshall (1952): a single sphere.
    RanzMarshall1952,
}

impl MassTransferModel {
    pub const ALL: [MassTransferModel; 3] = [
        MassTransferModel::Gunn1978,
        MassTransferModel::Froessling1938,
        MassTransferModel::RanzMarshall1952,
    ];

    /// The case-file name.
    pub fn name(self) -> &'static str {
        match self {
            MassTransferModel::Gunn1978 => "gunn1978",
            MassTransferModel::Froessling1938 => "froessling1938",
            MassTransferModel::RanzMarshall1952 => "ranz_marshall1952",
        }
    }

    /// `Sh` of this model (one `match` per call: for checks, not particle loops).
    pub fn sh(self, i: MassTransferInput) -> f64 {
        match self {
            MassTransferModel::Gunn1978 => Gunn1978.sh(i),
            MassTransferModel::Froessling1938 => Froessling1938.sh(i),
            MassTransferModel::RanzMarshall1952 => RanzMarshall1952.sh(i),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct S {
        mass_transfer: MassTransferModel,
    }

    #[test]
    fn registry_parses_names_and_lists_valid_ones() {
        for m in MassTransferModel::ALL {
            let s: S = toml::from_str(&format!("mass_transfer = {{ model = \"{}\" }}", m.name())).unwrap();
            assert_eq!(s.mass_transfer, m);
        }
        let e = toml::from_str::<S>("mass_transfer = { model = \"gun\" }").unwrap_err().to_string();
        assert!(e.contains("gunn1978"), "{e}");
    }

    /// A single sphere in still gas: pure diffusion, `Sh = 2`, for all three.
    #[test]
    fn diffusion_limit() {
        for m in MassTransferModel::ALL {
            let v = m.sh(MassTransferInput {
                eps: 1.0,
                re: 0.0,
                sc_cbrt: 1.0,
            });
            assert!((v - 2.0).abs() < 1e-12, "{}: {v}", m.name());
        }
    }
}
