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

#[cfg(test)]
mod tests {
    use super::*;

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
