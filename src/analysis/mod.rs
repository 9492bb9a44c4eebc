//! Riser post-processing (shared/spec/ANALYSES.md sections 2–5 and the
//! uncertainty rules of section 7) as pure functions of plain slices.
//!
//! Nothing here knows the solver's types: the caller extracts row profiles,
//! cell arrays, time series and per-particle values, and gets back plain
//! result structs (`Debug, Clone, Serialize`, so they can be written as JSON;
//! list-like outputs also have a CSV form). Units are SI and named on every
//! field and argument.
//!
//! | analysis | where |
//! |---|---|
//! | mean, standard error, batch means, histograms, steadiness (1, 7) | [`stats`] |
//! | plug-flow `K_ov` fit, `gamma_pf`, `Da`, resistances, local `K_ov` (2) | [`plugflow`] |
//! | tracer moments, `D_ax`, closed-vessel Peclet number (3) | [`rtd`] |
//! | projection, cluster detection, `gamma_cl` (4) | [`clusters`] |
//! | dense/dilute particle split, per-column particle means (5) | [`particles`] |
//!
//! Conventions shared by all submodules:
//! - Empty or degenerate input never panics: a result that does not exist is
//!   `None` (fits, moments, Peclet numbers) or NaN (means, efficiencies), as
//!   each function documents. Mismatched array lengths where the layout is
//!   fixed (cell arrays, paired particle arrays) are programming errors and
//!   panic with a message.
//! - Integrals over samples are trapezoid rules over the samples as given.
//! - Every mean comes with a standard error ([`stats::MeanSe`]); an error that
//!   cannot be estimated is NaN, never 0, so a trend test on it fails.
//!
//! Each submodule's docs list the choices it makes and why.

pub mod clusters;
pub mod particles;
pub mod plugflow;
pub mod rtd;
pub mod stats;

pub use stats::{batch_means, mean_se, Histogram, MeanSe};
