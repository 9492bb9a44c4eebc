//! Gas–particle drag laws (MODEL.md section 3).
//!
//! Every law returns the dimensionless drag `F(eps, Re)` in one common
//! normalisation, the one of Beetstra et al. (2007) as MODEL.md writes it:
//! ```text
//! Re     = eps rho |u - v| d / mu                (superficial-slip Reynolds number)
//! F_drag = 3 pi mu d eps F (u - v)               (N, on the particle)
//! beta   = 18 mu eps (1 - eps) F / d^2           (kg m^-3 s^-1)
//! ```
//! `u` is the interstitial gas velocity. `F_drag` excludes the
//! pressure-gradient force (`-V_p grad p`, applied separately), so in a
//! homogeneous fixed bed of superficial velocity `U` the gas momentum balance
//! `0 = -eps dp/dz - n F_drag` gives `-dp/dz = 18 mu (1 - eps) F U / (eps d^2)`.
//! A law written in its paper as a `beta` or a drag coefficient `C_d` is
//! converted to this `F` in its own file, and the conversion is stated there.
//!
//! Laws are unit structs implementing [`DragLaw`]; [`DragModel`] is the
//! registry a case file names (`drag = { model = "beetstra2007" }`). The
//! coupling stage matches on the model once per stage and runs a generic
//! kernel, never a per-particle `match`.

use serde::Deserialize;

pub mod beetstra2007;
pub mod di_felice1994;
pub mod gidaspow1994;
pub mod koch_hill2001;
pub mod schiller_naumann1935;
pub mod wen_yu1966;

pub use beetstra2007::Beetstra2007;
pub use di_felice1994::DiFelice1994;
pub use gidaspow1994::Gidaspow1994;
pub use koch_hill2001::KochHill2001;
pub use schiller_naumann1935::SchillerNaumann1935;
pub use wen_yu1966::WenYu1966;

/// What a drag law needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragInput {
    /// Gas volume fraction at the particle, (0, 1].
    pub eps: f64,
    /// `eps rho |u - v| d / mu`, >= 0.
    pub re: f64,
}

/// A drag law: `F(eps, Re)` in the normalisation of the module docs.
pub trait DragLaw: Copy + Send + Sync {
    /// Dimensionless drag `F`.
    fn f(&self, i: DragInput) -> f64;

    /// `F` of [`LANES`] particles (`eps[l]`, `re[l]`) at once, lane `l`
    /// bit for bit `f` of that lane: the coupling's closures take particles
    /// four at a time. A law whose `f` calls libm keeps this default (`f`
    /// lane by lane); one written on [`crate::closures::math`] overrides it
    /// with vector code.
    #[inline(always)]
    fn f_lanes(&self, eps: [f64; LANES], re: [f64; LANES]) -> [f64; LANES] {
        std::array::from_fn(|l| self.f(DragInput { eps: eps[l], re: re[l] }))
    }
}

/// Particles per call of [`DragLaw::f_lanes`] and
/// [`crate::closures::mass_transfer::MassTransferLaw::sh_lanes`]: the `f64`
/// lanes of an AVX2 register.
pub const LANES: usize = 4;

/// The drag laws a case can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DragModel {
    /// Beetstra, van der Hoef & Kuipers (2007): the reference law.
    #[default]
    Beetstra2007,
    /// Wen & Yu (1966).
    WenYu1966,
    /// Gidaspow (1994): Ergun below `eps = 0.8`, Wen–Yu above.
    Gidaspow1994,
    /// Di Felice (1994).
    DiFelice1994,
    /// Hill, Koch & Ladd (2001), in the blended form of Benyahia et al. (2006).
    KochHill2001,
    /// Schiller & Naumann (1935): a single sphere, no hindrance.
    SchillerNaumann1935,
}

impl DragModel {
    /// All models, in registry order.
    pub const ALL: [DragModel; 6] = [
        DragModel::Beetstra2007,
        DragModel::WenYu1966,
        DragModel::Gidaspow1994,
        DragModel::DiFelice1994,
        DragModel::KochHill2001,
        DragModel::SchillerNaumann1935,
    ];

    /// The case-file name.
    pub fn name(self) -> &'static str {
        match self {
            DragModel::Beetstra2007 => "beetstra2007",
            DragModel::WenYu1966 => "wen_yu1966",
            DragModel::Gidaspow1994 => "gidaspow1994",
            DragModel::DiFelice1994 => "di_felice1994",
            DragModel::KochHill2001 => "koch_hill2001",
            DragModel::SchillerNaumann1935 => "schiller_naumann1935",
        }
    }

    /// `F` of this model: one `match` per call, for checks and analyses, not
    /// for per-particle loops (those take a generic [`DragLaw`]).
    pub fn f(self, i: DragInput) -> f64 {
        match self {
            DragModel::Beetstra2007 => Beetstra2007.f(i),
            DragModel::WenYu1966 => WenYu1966.f(i),
            DragModel::Gidaspow1994 => Gidaspow1994.f(i),
            DragModel::DiFelice1994 => DiFelice1994.f(i),
            DragModel::KochHill2001 => KochHill2001.f(i),
            DragModel::SchillerNaumann1935 => SchillerNaumann1935.f(i),
        }
    }
}

/// The Schiller–Naumann single-sphere factor `C_d Re_s / 24`:
/// `1 + 0.15 Re_s^0.687` for `Re_s < 1000`, `0.44 Re_s / 24` above
/// (the Newton regime), shared by Schiller–Naumann, Wen–Yu and Gidaspow.
#[inline]
pub fn schiller_naumann_factor(re_s: f64) -> f64 {
    if re_s < 1000.0 {
        1.0 + 0.15 * re_s.powf(0.687)
    } else {
        0.44 * re_s / 24.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct S {
        drag: DragModel,
    }

    #[test]
    fn registry_parses_names_and_lists_valid_ones() {
        for m in DragModel::ALL {
            let s: S = toml::from_str(&format!("drag = {{ model = \"{}\" }}", m.name())).unwrap();
            assert_eq!(s.drag, m);
        }
        let e = toml::from_str::<S>("drag = { model = \"stokes\" }").unwrap_err().to_string();
        assert!(e.contains("beetstra2007") && e.contains("koch_hill2001"), "{e}");
    }

    /// Every law tends to Stokes drag (`F -> 1`) for a single sphere at
    /// vanishing Re, except Di Felice, whose Dallavalle `C_d` gives 0.96
    /// (`4.8^2 / 24`), and Koch–Hill, whose Oseen term gives 1 exactly.
    #[test]
    fn single_sphere_stokes_limit() {
        let i = DragInput { eps: 1.0, re: 1e-9 };
        for m in DragModel::ALL {
            let f = m.f(i);
            let expect = if m == DragModel::DiFelice1994 { 0.96 } else { 1.0 };
            assert!((f - expect).abs() < 2e-3, "{}: F = {f}", m.name());
        }
    }

    #[test]
    fn all_laws_finite_and_positive_over_range() {
        for m in DragModel::ALL {
            for &eps in &[0.35, 0.4, 0.5, 0.7, 0.8, 0.9, 0.99, 0.999999, 1.0] {
                for &re in &[0.0, 1e-8, 0.1, 1.0, 10.0, 100.0, 999.0, 1001.0, 1e4] {
                    let f = m.f(DragInput { eps, re });
                    assert!(f.is_finite() && f > 0.0, "{} eps {eps} Re {re}: {f}", m.name());
                }
            }
        }
    }
}
