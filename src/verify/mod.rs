//! The runner of the verification tree.
//!
//! Every case is a folder `verification/<area>/<case>/` holding
//! - `case.toml`: the scene (an ordinary cfddem case file, when the check runs one),
//! - `expected.toml`: which check computes the quantities, the tier (`fast` or
//!   `full`), and for each quantity its tolerance, kind, source and the reason
//!   for the tolerance; an `expected` value where it is a fixed number (a
//!   published or reference value), otherwise the check computes it
//!   (an analytic solution of the model),
//! - `README.md`: what the case shows.
//!
//! A check is a Rust function registered by name in [`registry`]. It returns
//! [`Measured`] records; the runner joins them with `expected.toml` into
//! [`Record`]s. A quantity listed in `expected.toml` that the check did not
//! measure is a failure, and so is a measured quantity that is not listed.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub mod coupling;
pub mod dem;
pub mod gas;
pub mod registry;
pub mod riser;
pub mod stability;
pub mod stability_coupling;
pub mod stability_gas;
pub mod work_precision;
pub mod wp_dem;
pub mod wp_riser;

/// The kind of a tolerance; kinds are never mixed in one quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// The same code path: exact or about 1e-12.
    Regression,
    /// Observed order of accuracy against an exact solution.
    Discretisation,
    /// Model against a reference program, correlation or published number.
    Reference,
}

/// How a tolerance is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Compare {
    /// `|value - expected| <= tolerance * |expected|`.
    #[default]
    Relative,
    /// `|value - expected| <= tolerance`.
    Absolute,
    /// `value <= expected + tolerance`: an upper bound.
    Below,
    /// `value >= expected - tolerance`: a lower bound.
    Above,
}

/// One quantity as a check measured it.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    pub quantity: String,
    pub value: f64,
    /// The expected value when the check computes it (an analytic solution).
    pub expected: Option<f64>,
    /// Where a computed expected value comes from.
    pub source: Option<String>,
}

impl Measured {
    /// A measurement with an expected value computed by the check.
    pub fn against(quantity: impl Into<String>, value: f64, expected: f64, source: impl Into<String>) -> Self {
        Self {
            quantity: quantity.into(),
            value,
            expected: Some(expected),
            source: Some(source.into()),
        }
    }
    /// A measurement whose expected value is fixed in `expected.toml`.
    pub fn value(quantity: impl Into<String>, value: f64) -> Self {
        Self {
            quantity: quantity.into(),
            value,
            expected: None,
            source: None,
        }
    }
}

/// What a check returns: the measured quantities and optional plots/data files
/// (paths under the output folder) for the report.
#[derive(Debug, Default)]
pub struct CheckOutput {
    pub measured: Vec<Measured>,
    pub artifacts: Vec<PathBuf>,
}

/// The context a check runs in.
pub struct CheckContext<'a> {
    /// The case folder.
    pub dir: &'a Path,
    /// Where the check may write plots and data.
    pub out: &'a Path,
    /// Run the full tier (longer, finer).
    pub full: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedQuantity {
    pub tolerance: f64,
    pub kind: Kind,
    #[serde(default)]
    pub compare: Compare,
    /// A fixed expected value; when absent the check computes it.
    pub expected: Option<f64>,
    /// Where the expected value comes from.
    pub source: Option<String>,
    /// Why the tolerance is what it is.
    pub reason: String,
    /// A known, reported shortfall: the quantity is still checked and shown
    /// as `FAIL (open)` when it fails, with this explanation, but does not
    /// fail the run. Every open item is listed in the report.
    pub open: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedFile {
    /// Name of the registered check function.
    pub check: String,
    /// `fast` (runs by default) or `full` (only with `--full`).
    #[serde(default = "default_tier")]
    pub tier: String,
    /// What physics the case checks, one sentence.
    pub physics: String,
    pub quantities: BTreeMap<String, ExpectedQuantity>,
}

fn default_tier() -> String {
    "fast".into()
}

/// One checked quantity, as printed and written to JSON.
#[derive(Debug, Clone, Serialize)]
pub struct Record {
    pub case: String,
    pub quantity: String,
    pub value: f64,
    pub expected: f64,
    pub tolerance: f64,
    pub compare: Compare,
    pub kind: Kind,
    pub source: String,
    pub reason: String,
    pub pass: bool,
    /// The open-shortfall note, when the quantity is a known failure.
    pub open: Option<String>,
    /// Wall time of the whole case, s.
    pub case_seconds: f64,
}

impl Record {
    /// Whether the record counts as a failure of the run (failed and not a
    /// known open shortfall).
    pub fn fails_run(&self) -> bool {
        !self.pass && self.open.is_none()
    }
}

/// Apply a tolerance.
pub fn passes(value: f64, expected: f64, tolerance: f64, compare: Compare) -> bool {
    if !value.is_finite() || !expected.is_finite() {
        return false;
    }
    match compare {
        Compare::Relative => (value - expected).abs() <= tolerance * expected.abs(),
        Compare::Absolute => (value - expected).abs() <= tolerance,
        Compare::Below => value <= expected + tolerance,
        Compare::Above => value >= expected - tolerance,
    }
}

/// A case of the tree.
#[derive(Debug, Clone)]
pub struct CaseEntry {
    /// `<area>/<case>`.
    pub name: String,
    pub dir: PathBuf,
    pub expected: ExpectedFile,
}

/// The areas of the tree, in run order.
pub const AREAS: [&str; 5] = ["dem", "gas", "coupling", "riser", "stability"];

/// Find the cases under `root` (the `verification/` folder) that match
/// `filter` (an area name, or a substring of `<area>/<case>`), for the tier.
pub fn discover(root: &Path, filter: Option<&str>, full: bool) -> Result<Vec<CaseEntry>, String> {
    let mut cases = Vec::new();
    for area in AREAS {
        let adir = root.join(area);
        let Ok(rd) = std::fs::read_dir(&adir) else { continue };
        let mut dirs: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("expected.toml").is_file())
            .collect();
        dirs.sort();
        for dir in dirs {
            let cname = dir.file_name().unwrap().to_string_lossy().to_string();
            let name = format!("{area}/{cname}");
            if let Some(f) = filter {
                if f != area && !name.contains(f) {
                    continue;
                }
            }
            let path = dir.join("expected.toml");
            let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let expected: ExpectedFile = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
            if expected.tier != "fast" && expected.tier != "full" {
                return Err(format!(
                    "{}: tier must be \"fast\" or \"full\", not {:?}",
                    path.display(),
                    expected.tier
                ));
            }
            if expected.tier == "full" && !full {
                continue;
            }
            cases.push(CaseEntry { name, dir, expected });
        }
    }
    Ok(cases)
}

/// Random sequential addition: up to `n` sphere centres of diameter `d` in
/// the cube `[0, l]^3` (at least `d/2` from every face), each candidate
/// drawn uniformly from `rng` and kept when it lies at least `min_sep` from
/// every kept centre, at most `max_tries` candidates. The search uses cells
/// of about `d` (their 27 neighbours), so `min_sep` up to the cell size is
/// enforced exactly; beyond it spheres still never overlap.
pub(crate) fn random_spheres(rng: &mut crate::rng::Rng, n: usize, d: f64, l: f64, min_sep: f64, max_tries: usize) -> Vec<[f64; 3]> {
    let nc = (l / d).floor().max(1.0) as usize;
    let cell = |x: f64| ((x / l * nc as f64) as usize).min(nc - 1);
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); nc * nc * nc];
    let mut xs: Vec<[f64; 3]> = Vec::with_capacity(n);
    let mut tries = 0usize;
    while xs.len() < n && tries < max_tries {
        tries += 1;
        let x = [(); 3].map(|_| rng.range(0.5 * d, l - 0.5 * d));
        let c = x.map(cell);
        let mut free = true;
        'search: for dk in -1i64..=1 {
            for dj in -1i64..=1 {
                for di in -1i64..=1 {
                    let q = [c[0] as i64 + di, c[1] as i64 + dj, c[2] as i64 + dk];
                    if q.iter().any(|&v| v < 0 || v >= nc as i64) {
                        continue;
                    }
                    for &o in &bins[(q[2] as usize * nc + q[1] as usize) * nc + q[0] as usize] {
                        let y = xs[o];
                        if (0..3).map(|a| (x[a] - y[a]).powi(2)).sum::<f64>() < min_sep * min_sep {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            bins[(c[2] * nc + c[1]) * nc + c[0]].push(xs.len());
            xs.push(x);
        }
    }
    xs
}

/// A `[[particles.init]]` list of frozen or mobile particles of diameter `d`.
pub(crate) fn particle_list(xs: &[[f64; 3]], vs: Option<&[[f64; 3]]>, d: f64, frozen: bool) -> String {
    use std::fmt::Write as _;
    let mut s = format!("[[particles.init]]\nkind = \"list\"\nfrozen = {frozen}\nparticles = [\n");
    for (i, x) in xs.iter().enumerate() {
        let v = vs.map(|v| v[i]).unwrap_or([0.0; 3]);
        let _ = writeln!(
            s,
            "  {{ x = [{:e}, {:e}, {:e}], v = [{:e}, {:e}, {:e}], d = {d:e} }},",
            x[0], x[1], x[2], v[0], v[1], v[2]
        );
    }
    s.push_str("]\n");
    s
}

/// Voidage of a settled bed's interior: the slab of cross-section `area`
/// (m^2) from two diameters `d` (m) above the floor (z = 0) to two below
/// the bed height `h_bed` (m), with each sphere's volume inside the slab
/// counted exactly (the segment between the planes). The reference
/// voidage for Ergun: the voidage from the bed height counts the rough top
/// (and Ergun's U_mf goes about as eps^3 / (1 - eps)). Counting whole
/// spheres by their centres, as before 2026-12-21, left the slab's two
/// faces to chance: in the 400-bead bed of `stability/wp_substeps_stiffness`
/// (about 75 spheres cut by a face) two pours that differed in the last
/// bits of the drag gave 0.439 and 0.419, and Ergun's U_mf 0.559 and
/// 0.496 m/s, while the measured U_mf moved by 1 %.
pub(crate) fn interior_voidage(p: &crate::dem::particles::Particles, area: f64, h_bed: f64, d: f64) -> f64 {
    let (z1, z2) = (2.0 * d, h_bed - 2.0 * d);
    let vol_in: f64 =
        p.x.iter()
            .zip(&p.radius)
            .map(|(x, &r)| {
                // The part of the sphere between the planes, in the sphere's
                // frame: pi * int_a^b (r^2 - s^2) ds.
                let (a, b) = ((z1 - x[2]).max(-r), (z2 - x[2]).min(r));
                if b > a {
                    std::f64::consts::PI * (r * r * (b - a) - (b.powi(3) - a.powi(3)) / 3.0)
                } else {
                    0.0
                }
            })
            .sum();
    1.0 - vol_in / (area * (z2 - z1))
}

/// Ergun's minimum fluidisation velocity, m/s: the positive root of
/// `1.75 phi rho U^2 / (eps^3 d) + 150 phi^2 mu U / (eps^3 d^2) = phi (rho_p - rho) g`
/// at voidage `eps` (`phi = 1 - eps`), spheres of diameter `d` (m) and
/// density `rho_p` in a gas of density `rho` (kg/m^3) and viscosity `mu`
/// (Pa s), gravity `g` (m/s^2).
pub(crate) fn ergun_u_mf(eps: f64, d: f64, rho: f64, mu: f64, rho_p: f64, g: f64) -> f64 {
    let phi = 1.0 - eps;
    let (ea, eb, ec) = (
        1.75 * phi * rho / (eps.powi(3) * d),
        150.0 * phi * phi * mu / (eps.powi(3) * d * d),
        phi * (rho_p - rho) * g,
    );
    (-eb + (eb * eb + 4.0 * ea * ec).sqrt()) / (2.0 * ea)
}

/// Mean gas pressure over the cells of z-plane `k`, Pa.
pub(crate) fn plane_mean_pressure(gas: &crate::gas::Gas, k: isize) -> f64 {
    let g = &gas.grid;
    let mut sum = 0.0;
    for j in 0..g.n[1] as isize {
        for i in 0..g.n[0] as isize {
            sum += gas.p[g.idx(i, j, k)];
        }
    }
    sum / (g.n[0] * g.n[1]) as f64
}

/// The bed pressure drop of a column fed from below with a zero-pressure
/// outflow on top, Pa: the mean pressure of the lowest cells (centres half a
/// cell above the inlet) less the gas column above those centres. The
/// kernel merges the half control volume below the first interior z face
/// into that face (`coupling::kernel`), so the drag of the beads below the
/// first centres acts on the gas above them and this is the gas's whole
/// force on the beads per area; extrapolating the pressure to the inlet
/// face, `1.5 p_0 - 0.5 p_1`, counts the bottom half cell twice.
pub(crate) fn bed_pressure_drop(gas: &crate::gas::Gas) -> f64 {
    let g = &gas.grid;
    let lz = g.h[2] * g.n[2] as f64;
    plane_mean_pressure(gas, 0) + gas.params.rho * gas.params.gravity[2] * (lz - 0.5 * g.h[2])
}

/// An error's text, for `map_err` in the checks.
pub(crate) fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The folder under `out` where a case writes its artifacts.
pub fn case_out_dir(out: &Path, case: &CaseEntry) -> PathBuf {
    out.join(case.name.replace('/', "__"))
}

/// Run one case and join its measurements with the expectations.
pub fn run_case(case: &CaseEntry, out: &Path, full: bool) -> Vec<Record> {
    let t0 = std::time::Instant::now();
    let case_out = case_out_dir(out, case);
    let _ = std::fs::create_dir_all(&case_out);
    let ctx = CheckContext {
        dir: &case.dir,
        out: &case_out,
        full,
    };
    let result = registry::run(&case.expected.check, &ctx);
    let secs = t0.elapsed().as_secs_f64();
    let mut records = Vec::new();
    let fail = |quantity: &str, reason: String| Record {
        case: case.name.clone(),
        quantity: quantity.to_string(),
        value: f64::NAN,
        expected: f64::NAN,
        tolerance: 0.0,
        compare: Compare::Relative,
        kind: Kind::Regression,
        source: String::new(),
        reason,
        pass: false,
        open: None,
        case_seconds: secs,
    };
    let output = match result {
        Ok(o) => o,
        Err(e) => {
            records.push(fail("(case)", format!("check failed to run: {e}")));
            return records;
        }
    };
    let mut seen = std::collections::BTreeSet::new();
    for m in &output.measured {
        seen.insert(m.quantity.clone());
        let Some(q) = case.expected.quantities.get(&m.quantity) else {
            let mut r = fail(&m.quantity, "measured but not listed in expected.toml".into());
            r.value = m.value;
            records.push(r);
            continue;
        };
        let (expected, source) = match (q.expected, m.expected) {
            (Some(e), _) => (e, q.source.clone().unwrap_or_default()),
            (None, Some(e)) => (e, q.source.clone().or(m.source.clone()).unwrap_or_default()),
            (None, None) => {
                records.push(fail(&m.quantity, "no expected value in expected.toml nor from the check".into()));
                continue;
            }
        };
        records.push(Record {
            case: case.name.clone(),
            quantity: m.quantity.clone(),
            value: m.value,
            expected,
            tolerance: q.tolerance,
            compare: q.compare,
            kind: q.kind,
            source,
            reason: q.reason.clone(),
            pass: passes(m.value, expected, q.tolerance, q.compare),
            open: q.open.clone(),
            case_seconds: secs,
        });
    }
    for name in case.expected.quantities.keys() {
        if !seen.contains(name) {
            records.push(fail(name, "listed in expected.toml but not measured".into()));
        }
    }
    records
}

#[cfg(test)]
mod tests {
    use super::interior_voidage;
    use crate::closures::contact::Vec3;
    use crate::dem::particles::{NewParticle, Particles};
    use std::f64::consts::PI;

    /// Spheres inside, outside and cut by the slab's faces count with the
    /// volume they have between the faces.
    #[test]
    fn interior_voidage_counts_each_sphere_inside_the_slab() {
        let (d, r) = (1e-3, 0.5e-3);
        // Slab z in (2d, h - 2d) = (2, 6) mm over 1e-5 m^2.
        let (h, area) = (8e-3, 1e-5);
        let mut p = Particles::default();
        let mut put = |z: f64| {
            p.push(NewParticle {
                x: Vec3::new(0.0, 0.0, z),
                v: Vec3::zeros(),
                w: Vec3::zeros(),
                radius: r,
                density: 2500.0,
                material: 0,
                frozen: false,
                active: true,
                id: None,
            });
        };
        // Inside; centred on the lower face (half inside); on the upper face
        // with its centre outside by r/2 (a cap of height r/2); outside.
        put(4e-3);
        put(2e-3);
        put(6e-3 + 0.5 * r);
        put(1e-3);
        let sphere = 4.0 / 3.0 * PI * r.powi(3);
        let cap = PI * (0.5 * r).powi(2) * (3.0 * r - 0.5 * r) / 3.0;
        let solid = sphere + 0.5 * sphere + cap;
        let want = 1.0 - solid / (area * 4e-3);
        let got = interior_voidage(&p, area, h, d);
        assert!((got - want).abs() < 1e-14, "{got} against {want}");
    }
}
