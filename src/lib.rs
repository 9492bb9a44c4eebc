//! # cfddem: CFD-DEM for dense gas–particle flows
//!
//! Soft-sphere DEM particles, two-way coupled to a volume-averaged gas solver on
//! a staggered Cartesian grid, with species transport and a first-order surface
//! reaction. The model is written out in `shared/spec/MODEL.md`; each equation
//! lives in exactly one place of this crate:
//!
//! | equation | where |
//! |---|---|
//! | particle motion (P1, P2), integration | [`dem::integrate`] |
//! | soft-sphere contact laws | [`closures::contact`] |
//! | neighbour search and contact history | [`dem::neighbor`] |
//! | walls | [`dem::walls`] |
//! | gas continuity and momentum (G1, G2) | [`gas`] (`gas/momentum.rs`, projection in `gas/mod.rs`) |
//! | species (G3) with Zehner–Schluender Dbed (G4) | [`gas::species`], [`gas::dbed_zehner_schluender`] |
//! | convection schemes (upwind, Barton, van Leer) | [`gas::convection`] |
//! | staggered grid, patches, ghost cells | [`grid`] |
//! | pressure and implicit solves | [`linsolve`] (multigrid preconditioner: [`linsolve::multigrid`]) |
//! | drag laws (MODEL.md 3) | [`closures::drag`] |
//! | Sherwood correlations (MODEL.md 4) | [`closures::mass_transfer`] |
//! | coupling kernel (MODEL.md 5) | [`coupling::kernel`] |
//! | interphase momentum and species exchange (P1, S_p, S_e) | [`coupling`] |
//!
//! ## Units
//! SI throughout: metres, kilograms, seconds, newtons, pascals. A quantity's
//! unit is named in its doc comment or its name.
//!
//! ## Module map
//! - [`analysis`]: riser post-processing (ANALYSES.md) as pure functions of
//!   plain slices: plug-flow fit, tracer dispersion, clusters, statistics.
//! - [`case`]: case files (TOML) -> validated, typed parameters. The only module
//!   that knows key names and strings.
//! - [`closures`]: pure correlations (contact laws, drag, mass transfer).
//! - [`coupling`]: the only module that sees both particles and gas: kernel
//!   weights, voidage, interpolation, deposition, exchange budgets.
//! - [`dem`]: particles (struct of arrays), neighbour search, contacts, walls,
//!   integration, insertion.
//! - [`simulation`]: a simulation composed of optional parts, its ordered step
//!   stages with timers.
//! - [`gas`], [`grid`], [`linsolve`]: the gas phase on its staggered grid
//!   and the Krylov/multigrid solvers.
//! - [`output`]: atomic CSV and JSON writes, ParaView files ([`output::vtk`]),
//!   SVG charts ([`output::plot`]) and the validation report ([`output::report`]).
//! - [`sampling`] (during a run) and [`riser`] (at its end): the riser
//!   analyses of ANALYSES.md on the pure functions of `analysis`.
//! - [`verify`]: the runner of the verification tree in `verification/`.
//!
//! Dependency direction: `closures` <- `dem`, `gas` <- `coupling` <-
//! `simulation` <- `output`; `case` is read by `simulation` and the binary only.

pub mod analysis;
pub mod case;
pub mod checkpoint;
pub mod closures;
pub mod coupling;
pub mod dem;
pub mod gas;
pub mod grid;
pub mod linsolve;
pub mod output;
pub mod riser;
pub mod rng;
pub mod sampling;
pub mod simulation;
pub mod timers;
pub mod verify;
