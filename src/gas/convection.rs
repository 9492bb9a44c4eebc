//! Convection schemes: the face value of a transported quantity from the
//! upstream cell `C`, the far-upstream cell `U` and the downstream cell `D`.
//!
//! They enter by deferred correction: first-order upwind in the matrix, the
//! difference `phi_f - C` times the mass flux on the right-hand side from the
//! previous time level. Where `U` (or `D`) lies outside the domain the face
//! uses first-order upwind.

use serde::Deserialize;

/// The convection scheme (`gas.scheme` in case files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// First-order upwind: `phi_f = C`.
    Upwind,
    /// Barton's scheme (MODEL.md section 7), the reference code's:
    /// `LUD = 1.5 C - 0.5 U`, `CD = (C + D) / 2`;
    /// `phi_f = min(C, max(LUD, CD))` if `D <= C`, else `max(C, min(LUD, CD))`.
    Barton,
    /// Van Leer's TVD limiter (van Leer 1974):
    /// `phi_f = C + psi(r) (D - C) / 2`, `r = (C - U) / (D - C)`,
    /// `psi = (r + |r|) / (1 + |r|)`.
    VanLeer,
}

impl Scheme {
    /// The CFL number up to which the explicit (deferred) part keeps the
    /// scheme bounded (no new extrema), a sufficient bound: `2 / K` with
    /// `K = sup psi(r) / r` of the limiter (Barton 1, van Leer 2); upwind is
    /// implicit and bounded at any CFL. None of the schemes has a stability
    /// limit (von Neumann analysis and runs in `verification/stability/
    /// gas_cfl`: bounded up to CFL 2.18 for Barton and 1.23 for van Leer,
    /// stable up to 200); above this bound fronts may overshoot by a few
    /// per cent of their height.
    pub fn bounded_cfl(self) -> f64 {
        let k = k_sup(self);
        if k > 0.0 {
            2.0 / k
        } else {
            f64::INFINITY
        }
    }

    /// The case-file name.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Upwind => "upwind",
            Scheme::Barton => "barton",
            Scheme::VanLeer => "van_leer",
        }
    }
}

/// `K = sup_{r > 0} psi(r) / r` of `scheme`, sampled from its own face
/// value over r = 1e-6 .. 1e6: `U = 0, C = 1, D = 1 + 1/r`, so `C - U = 1`
/// and `psi / r = 2 (phi_f - C)`.
pub fn k_sup(scheme: Scheme) -> f64 {
    let mut k: f64 = 0.0;
    for i in -600..=600 {
        let r = 10f64.powf(i as f64 / 100.0);
        k = k.max(2.0 * (face_value(scheme, 0.0, 1.0, 1.0 + 1.0 / r) - 1.0));
    }
    k
}

/// A note when `cfl_max` lets the scheme leave its bounded range, for
/// `cfddem check` and `cfddem run` (a note, not an error: the run is stable).
pub fn cfl_note(scheme: Scheme, cfl_max: f64) -> Option<String> {
    (cfl_max > scheme.bounded_cfl()).then(|| {
        format!(
            "note: gas.cfl_max = {cfl_max} lets the {} scheme run above its boundedness bound (CFL {}): where the CFL number exceeds it, fronts may overshoot by a few per cent (stable; see verification/stability/gas_cfl)",
            scheme.name(),
            scheme.bounded_cfl()
        )
    })
}

/// Face value by `scheme` from far-upstream `u`, upstream `c`, downstream `d`.
#[inline]
pub fn face_value(scheme: Scheme, u: f64, c: f64, d: f64) -> f64 {
    match scheme {
        Scheme::Upwind => c,
        Scheme::Barton => {
            let lud = 1.5 * c - 0.5 * u;
            let cd = 0.5 * (c + d);
            if d <= c {
                c.min(lud.max(cd))
            } else {
                c.max(lud.min(cd))
            }
        }
        Scheme::VanLeer => {
            let dc = d - c;
            let cu = c - u;
            // psi(r) (D - C) / 2 with r = cu / dc, written without dividing by dc.
            if cu * dc <= 0.0 {
                c
            } else {
                // psi(r) dc = 2 r dc / (1 + r) = 2 cu dc / (dc + cu) for r > 0.
                c + cu * dc / (dc + cu)
            }
        }
    }
}

/// `$body` with `$face` bound to the face value of `$scheme` as a closure
/// of one scheme per arm ([`face_value`] with the scheme fixed), so that a
/// loop over faces in `$body` is compiled once per scheme, its scheme
/// branches folded (the row loops of the momentum and species assembly).
macro_rules! with_face_value {
    ($scheme:expr, |$face:ident| $body:expr) => {{
        use $crate::gas::convection::{face_value, Scheme};
        match $scheme {
            Scheme::Upwind => {
                let $face = |u: f64, c: f64, d: f64| face_value(Scheme::Upwind, u, c, d);
                $body
            }
            Scheme::Barton => {
                let $face = |u: f64, c: f64, d: f64| face_value(Scheme::Barton, u, c, d);
                $body
            }
            Scheme::VanLeer => {
                let $face = |u: f64, c: f64, d: f64| face_value(Scheme::VanLeer, u, c, d);
                $body
            }
        }
    }};
}
pub(crate) use with_face_value;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundedness_bounds_of_the_limiters() {
        assert_eq!(Scheme::Upwind.bounded_cfl(), f64::INFINITY);
        assert!((Scheme::Barton.bounded_cfl() - 2.0).abs() < 1e-9);
        assert!((Scheme::VanLeer.bounded_cfl() - 1.0).abs() < 1e-3);
        assert!(cfl_note(Scheme::Barton, 3.0).unwrap().contains("gas.cfl_max = 3"));
        assert!(cfl_note(Scheme::Barton, 1.0).is_none() && cfl_note(Scheme::Upwind, 10.0).is_none());
    }

    #[test]
    fn schemes_on_linear_data_and_extrema() {
        // Linear data: Barton picks between LUD and CD (both exact at a face
        // of linear data: LUD = CD = 1.5), van Leer reproduces it.
        for s in [Scheme::Barton, Scheme::VanLeer] {
            assert!((face_value(s, 0.0, 1.0, 2.0) - 1.5).abs() < 1e-15);
            assert!((face_value(s, 2.0, 1.0, 0.0) - 0.5).abs() < 1e-15);
            // A local maximum at C: upwind.
            assert_eq!(face_value(s, 0.0, 1.0, 0.5), 1.0);
        }
        assert_eq!(face_value(Scheme::Upwind, 0.0, 1.0, 2.0), 1.0);
        // Boundedness: the face value lies between C and D.
        for &(u, c, d) in &[(0.0, 0.2, 1.0), (0.0, 0.9, 1.0), (1.0, 0.1, 0.0), (0.3, 0.31, 0.32)] {
            for s in [Scheme::Barton, Scheme::VanLeer] {
                let f = face_value(s, u, c, d);
                assert!(f >= c.min(d) - 1e-15 && f <= c.max(d) + 1e-15, "{s:?} {u} {c} {d} -> {f}");
            }
        }
    }
}
