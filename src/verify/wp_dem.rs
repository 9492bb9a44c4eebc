//! Work–precision studies of the DEM step, the coupling kernel and the DEM
//! sub-steps and stiffness softening (issue 7, charts 1, 4 and 5). Each
//! check makes every point of its charts from real runs, times them with
//! [`timed`] (median wall time) and writes the studies with
//! [`Study::write`].
//!
//! ## DEM step and contact law (`wp_dem_step`)
//! A batch of `P` independent head-on binary collisions in one scene (pairs
//! of 0.85 mm glass beads, 2500 kg/m3, 1 m/s closing speed, no gravity, no
//! friction, pairs 3 diameters apart so that no two pairs ever touch; the
//! particle sort is off so that the indices stay the pairs'). The pairs start
//! at gaps spread over one step of travel, so the contacts begin at `P`
//! phases of the step grid; each point's error is the worst over the phases
//! (as `dem_head_on` does with 8 phases). One batch is one timed run, so the
//! wall time is measurable and scales with the number of collisions.
//! - Laws: the linear spring-dashpot (k_n = 1600 N/m, e_n = 0.9) and
//!   Hertz–Mindlin (E = 5e7 Pa, nu = 0.45, e_n = 0.9); integrations:
//!   `windowed` and `classic`, and for the linear law also `windowed`
//!   without the step calibration of the damping (`dem::calibration`), the
//!   line `windowed_uncalibrated`. Five lines.
//! - Steps: t_c/5, t_c/10, t_c/20, t_c/50, t_c/100, with t_c the linear
//!   law's exact damped contact time, `sqrt(m_ab (pi^2 + ln^2 e_n) / k_n)`,
//!   and Hertz's undamped estimate `2.87 (m*^2/(R* E*^2 v))^(1/5)` at 1 m/s
//!   (the value the step guard uses).
//! - References: the linear law's exact restitution (the input e_n) and its
//!   exact contact time t_c. For Hertz with the Tsuji-type damping there is
//!   no closed form of either (the damping `2 sqrt(5/6) beta sqrt(S_n m*)`
//!   only approximates e_n): the reference is the law's own converged
//!   solution, the classic integration at t_c/2000, the mean over 16 phases
//!   (choice: this makes the Hertz lines pure step error; the law's offset
//!   from its input e_n and from Johnson's undamped duration is recorded
//!   separately).
//! - Errors: relative, `|e - e_ref| / e_ref` and `|t - t_ref| / t_ref`, the
//!   worst phase. The observed order is the least-squares slope of
//!   `ln error` against `ln dt` over the line's points.
//! - The cheapest adequate setting: the cheapest point whose worst-phase
//!   restitution error is at most 1 % (and, for the duration chart, whose
//!   duration error is at most 1 %).
//!
//! ## Coupling kernel width and method (`wp_kernel`)
//! - Smoothness: 1,565 frozen 0.85 mm spheres placed by random sequential
//!   addition (no overlaps) at solid fraction 0.2 in a closed box of 16^3
//!   cells one diameter wide; the error is the standard deviation of the
//!   cell voidage over the cells at least 3 cells from the walls (beyond the
//!   widest kernel, so the mirror at the walls plays no part). A second
//!   measure: one particle moved across two cells in steps of h/20, the
//!   largest change of any cell's voidage in one step (the centroid moves
//!   `V_p / V_cell` at once). Cost: one `Coupling::map` (weights, voidage,
//!   drag coefficients), the median of repeated timings of 10 maps.
//! - Settling: a 29.33 um glass sphere (Schiller–Naumann, whose force does
//!   not depend on the voidage, so only the gas velocity the particle sees
//!   matters; Re_t = 0.1, the Stokes regime where the self-induced gas
//!   velocity of unresolved CFD–DEM is largest) released at the analytic v_t
//!   near the top of 8 x 8 x 24 cells of 3 d, periodic across, no-slip
//!   floor, outflow on top; gas step tau_p/100, 10 sub-steps, 3 tau_p; the
//!   error is the mean velocity over the last tau_p against v_t. Cost: the
//!   whole coupled run (the gas solve dominates). Each setting also runs
//!   with `coupling.self_induced_correction` (its own chart lines), and the
//!   centroid, 1.5 d and 3 d again for a 100 um sphere (Re_t = 3.1, the
//!   Oseen weakening of the disturbance; `wp_kernel_settling_re3`).
//! - Adequate: voidage std at most 0.05; settling within 10 % (stated
//!   tolerances; "within 5 % of the finest" has no meaning for a smoothness
//!   that keeps falling with the width). Timings of the map are noisy and
//!   nearly flat for the settling run, so the quantities name the narrowest
//!   adequate width (deterministic), the cheapest by construction.
//!
//! ## Sub-steps and stiffness softening (`wp_substeps_stiffness`)
//! A reduced bed (stated): 800 (full) or 400 (fast) beads of 0.85 mm in a
//! 5 x 5 x 60 mm column (gas 2 x 2 x 24 cells of 2.5 mm, free-slip walls,
//! superficial inflow below, outflow on top), riser contact parameters.
//! The beads are poured once from a loose lattice (k_n = 1600 N/m, 0.15 s);
//! every setting restarts from that bed (choice: the cost is that of the
//! measurement, not of the pour; the softer beds' packing differs only by
//! their overlaps), rests 0.02 s at its own stiffness, then the inflow rises
//! linearly from 0 to 2.1 U_mf (Ergun at the bed's interior voidage) over
//! 0.3 s.
//! - Packed-bed error: the interior pressure gradient (between the cell
//!   centres k = 1 and 70 % of the bed height) against the Beetstra law's
//!   `18 mu phi F U/(eps d^2)` at those cells' voidage, the mean relative
//!   deviation over the samples with U in [0.3, 0.6] U_mf.
//! - Fluidisation-curve error: U_mf where the fixed-bed fit
//!   `dp = a U + b U^2` (samples below 0.7 W/A) meets the measured plateau
//!   (mean dp for U in [1.4, 2.0] U_mf), against Ergun at the bed's
//!   interior voidage (the slab more than two diameters from the floor and
//!   the top, each sphere's volume in it exact: the voidage from the bed
//!   height counts the rough top, 0.464 against 0.434 inside for the
//!   400-bead bed, and Ergun's U_mf goes about as eps^3 / (1 - eps), so it
//!   put the shallow bed's reference 19 % high). dp is the mean pressure of the lowest cells (centres
//!   half a cell above the inlet) minus the outlet's, less the gas column
//!   above those centres: the gas's whole force on the beads, the measure of
//!   coupling/min_fluidisation (the inlet-face extrapolation used before
//!   counted the bottom half cell twice).
//! - Lines: stiffness k_n = 400, 1600, 6400, 25,600 N/m with the DEM step
//!   at t_c/10 and the gas step fixed (t_c(400)/2), i.e. 5, 10, 20, 40
//!   sub-steps; sub-steps 1, 5, 10, 50 at k_n = 1600 N/m and t_c/10 (the
//!   gas step varies). One timing per run (each costs tens of seconds).
//! - The finest setting is the stiffest bed (smallest step); adequate is
//!   within 5 percentage points of its error.
//! - The floor's share of the weight over the plateau's samples
//!   (`Dem::wall_impulse`, reported per setting), and under a held inflow of
//!   1.7 U_mf (batch means over many slugging periods, `hold_floor`) on
//!   the default z cells and on cells half as high (the same poured bed,
//!   k_n = 1600 N/m, 10 sub-steps): the held share must fall at least as
//!   fast as the cell height within two standard errors of the ratio
//!   (`floor_share_refinement_excess_se`) and fall significantly
//!   (`floor_share_refinement_fall_se`), the sign that what the floor keeps
//!   under a fluidising inflow is a discretisation error (where it arises
//!   is open; see the case's README).

use crate::case::Case;
use crate::closures::contact::{ContactLaw, HertzMindlin, LinearSpringDashpot};
use crate::closures::drag::{DragInput, DragModel};
use crate::dem::Dem;
use crate::simulation::Simulation;
use crate::verify::registry::CheckFn;
use crate::verify::work_precision::{timed, Study};
use crate::verify::{e2s, particle_list, CheckContext, CheckOutput, Measured};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The work–precision checks, by name.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("wp_dem_step", dem_step as CheckFn),
        ("wp_kernel", kernel as CheckFn),
        ("wp_substeps_stiffness", substeps_stiffness as CheckFn),
    ]
}

// ---------------------------------------------------------------------------
// 1. DEM step and contact law.

const D: f64 = 0.85e-3;
const RHO_P: f64 = 2500.0;
const K_N: f64 = 1600.0;
const E_N: f64 = 0.9;
const YOUNG: f64 = 5e7;
const POISSON: f64 = 0.45;
/// Closing speed of every pair, m/s.
const V_REL: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum LawKind {
    Linear,
    Hertz,
}

impl LawKind {
    fn name(self) -> &'static str {
        match self {
            LawKind::Linear => "linear",
            LawKind::Hertz => "hertz",
        }
    }
    fn toml(self) -> String {
        match self {
            LawKind::Linear => {
                format!("{{ model = \"linear_spring_dashpot\", k_n = {K_N}, e_n = {E_N}, e_t = 0.9, mu = 0.0 }}")
            }
            LawKind::Hertz => format!(
                "{{ model = \"hertz_mindlin\", youngs_modulus = {YOUNG:e}, poisson_ratio = {POISSON}, e_n = {E_N}, mu = 0.0, characteristic_velocity = {V_REL} }}"
            ),
        }
    }
    /// The contact time the step is scaled with, s (module docs).
    fn t_c(self) -> f64 {
        let m_ab = 0.5 * RHO_P * PI / 6.0 * D.powi(3);
        match self {
            LawKind::Linear => LinearSpringDashpot::new(K_N, E_N, 0.9, 0.0).contact_time(m_ab, 0.0, V_REL),
            LawKind::Hertz => HertzMindlin::new(YOUNG, POISSON, E_N, 0.0).contact_time(m_ab, 0.25 * D, V_REL),
        }
    }
}

/// Worst-phase and mean results of one batch of collisions.
#[derive(Debug, Clone, Copy)]
struct Batch {
    /// Restitution and duration of every pair: (min, max, mean).
    e: [f64; 3],
    t: [f64; 3],
    /// Wall time of the stepping alone (the scene's set-up excluded), s.
    step_s: f64,
}

/// `pairs` head-on collisions with the law `law`, integration `scheme`, step
/// `dt` (s); the pair `p` starts with a gap of `(0.5 + p / pairs)` steps of
/// travel.
fn batch(law: LawKind, scheme: &str, dt: f64, pairs: usize) -> Result<Batch, String> {
    let r = 0.5 * D;
    let side = (pairs as f64).sqrt().ceil() as usize;
    let (mut xs, mut vs) = (Vec::with_capacity(2 * pairs), Vec::with_capacity(2 * pairs));
    for p in 0..pairs {
        let gap = (0.5 + p as f64 / pairs as f64) * V_REL * dt;
        let (y, z) = ((p % side) as f64 * 3.0 * D, (p / side) as f64 * 3.0 * D);
        xs.push([-(r + 0.5 * gap), y, z]);
        vs.push([0.5 * V_REL, 0.0, 0.0]);
        xs.push([r + 0.5 * gap, y, z]);
        vs.push([-0.5 * V_REL, 0.0, 0.0]);
    }
    // `windowed_uncalibrated`: the windowed scheme with the continuous damping
    // coefficient (no step calibration, `dem::calibration`).
    let (integration, calibrate) = match scheme {
        "windowed_uncalibrated" => ("windowed", "calibrate_damping = false\n"),
        s => (s, ""),
    };
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\nsort_interval = 0\ncontact_integration = \"{integration}\"\n{calibrate}contact = {}\n{}",
        law.toml(),
        particle_list(&xs, Some(&vs), D, false)
    );
    let case = Case::from_toml(&text, Path::new(".")).map_err(e2s)?;
    let mut dem = Dem::from_case(case.particles.as_ref().ok_or("no particles")?, &case.base_dir, 1).map_err(e2s)?;
    let gap = |dem: &Dem, p: usize| {
        let x = &dem.particles.x;
        (x[2 * p + 1] - x[2 * p]).norm() - 2.0 * r
    };
    let mut g_prev: Vec<f64> = (0..pairs).map(|p| gap(&dem, p)).collect();
    let mut start = vec![f64::NAN; pairs];
    let mut end = vec![f64::NAN; pairs];
    let mut open = pairs;
    let mut after = 0;
    let max_steps = (20.0 * law.t_c() / dt) as usize + 100;
    let t0 = std::time::Instant::now();
    for _ in 0..max_steps {
        let t_prev = dem.time;
        dem.step().map_err(e2s)?;
        for p in 0..pairs {
            let g = gap(&dem, p);
            let gp = g_prev[p];
            if start[p].is_nan() && gp > 0.0 && g <= 0.0 {
                start[p] = t_prev + dt * gp / (gp - g);
            } else if !start[p].is_nan() && end[p].is_nan() && gp <= 0.0 && g > 0.0 {
                end[p] = t_prev + dt * (-gp) / (g - gp);
                open -= 1;
            }
            g_prev[p] = g;
        }
        // Two more steps after the last separation: the window may still act.
        if open == 0 {
            after += 1;
            if after > 2 {
                break;
            }
        }
    }
    let step_s = t0.elapsed().as_secs_f64();
    if open > 0 {
        return Err(format!("{open} of {pairs} contacts did not end within {max_steps} steps"));
    }
    let v = &dem.particles.v;
    let mut e = [f64::INFINITY, f64::NEG_INFINITY, 0.0];
    let mut t = [f64::INFINITY, f64::NEG_INFINITY, 0.0];
    for p in 0..pairs {
        let ep = (v[2 * p + 1].x - v[2 * p].x) / V_REL;
        let tp = end[p] - start[p];
        for (acc, val) in [(&mut e, ep), (&mut t, tp)] {
            acc[0] = acc[0].min(val);
            acc[1] = acc[1].max(val);
            acc[2] += val / pairs as f64;
        }
    }
    Ok(Batch { e, t, step_s })
}

/// The accuracy of an adequate DEM setting: 1 % relative error.
const ADEQUATE: f64 = 0.01;

/// Median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The worst relative deviation of a (min, max, mean) triple from `reference`.
fn worst(v: [f64; 3], reference: f64) -> f64 {
    ((v[0] - reference).abs()).max((v[1] - reference).abs()) / reference.abs()
}

/// Least-squares slope of `ln y` against `ln x`.
fn slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &(x, y) in pts {
        let (lx, ly) = (x.ln(), y.ln());
        sx += lx;
        sy += ly;
        sxx += lx * lx;
        sxy += lx * ly;
    }
    (n * sxy - sx * sy) / (n * sxx - sx * sx)
}

fn dem_step(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    // Fast: 500 phases, the median of 3 timings; full: 2000 phases, 5 timings.
    let (pairs, repeats) = if ctx.full { (2000, 5) } else { (500, 3) };
    let divisors = [5.0, 10.0, 20.0, 50.0, 100.0];
    let mut rest = Study::new(
        format!("DEM step and contact law: restitution ({pairs} head-on collisions per run)"),
        "worst relative restitution error",
    );
    let mut dur = Study::new(
        format!("DEM step and contact law: contact duration ({pairs} head-on collisions per run)"),
        "worst relative contact-duration error",
    );
    for law in [LawKind::Linear, LawKind::Hertz] {
        let tc = law.t_c();
        let (e_ref, t_ref) = match law {
            LawKind::Linear => (E_N, tc),
            LawKind::Hertz => {
                let b = batch(law, "classic", tc / 2000.0, 16)?;
                // The law's own offsets from its input e_n and from Johnson's
                // undamped duration (2.868 (m*^2/(R* E*^2 v))^(1/5)).
                let johnson = tc * 2.868 / 2.87;
                out.measured.push(Measured::against(
                    "hertz_converged_restitution",
                    b.e[2],
                    E_N,
                    "the input e_n of the Tsuji-damped Hertz law",
                ));
                out.measured
                    .push(Measured::value("hertz_converged_duration_over_johnson", b.t[2] / johnson));
                (b.e[2], b.t[2])
            }
        };
        // The step calibration of the damping exists for the linear law only.
        let schemes: &[&str] = match law {
            LawKind::Linear => &["windowed", "windowed_uncalibrated", "classic"],
            LawKind::Hertz => &["windowed", "classic"],
        };
        for &scheme in schemes {
            let method = format!("{} {scheme}", law.name());
            let (mut pe, mut pt) = (Vec::new(), Vec::new());
            for n in divisors {
                let dt = tc / n;
                // The cost is the median stepping time of the repeats.
                let mut times = Vec::new();
                let (b, _) = timed(repeats, || {
                    let b = batch(law, scheme, dt, pairs)?;
                    times.push(b.step_s);
                    Ok(b)
                })?;
                let cost = median(&mut times);
                // The spread of the repeats (median sorts them): the timing
                // noise of this point, s.
                let spread = times.last().copied().unwrap_or(0.0) - times.first().copied().unwrap_or(0.0);
                let (ee, et) = (worst(b.e, e_ref), worst(b.t, t_ref));
                let label = format!("t_c/{n}");
                let p = rest.push(&method, label.clone(), cost, ee);
                p.extra.push(("dt_over_tc".into(), 1.0 / n));
                p.extra.push(("duration_error".into(), et));
                p.extra.push(("cost_spread_s".into(), spread));
                let p = dur.push(&method, label, cost, et);
                p.extra.push(("dt_over_tc".into(), 1.0 / n));
                p.extra.push(("restitution_error".into(), ee));
                pe.push((1.0 / n, ee.max(1e-16)));
                pt.push((1.0 / n, et.max(1e-16)));
                if n == 50.0 {
                    out.measured
                        .push(Measured::value(format!("restitution_error_tc50_{}_{scheme}", law.name()), ee));
                    out.measured
                        .push(Measured::value(format!("duration_error_tc50_{}_{scheme}", law.name()), et));
                }
                eprintln!("{method} t_c/{n}: e err {ee:.3e} t err {et:.3e} cost {cost:.4} s");
            }
            // The largest step (the cheapest of the line) within 1 % on both.
            let largest = pe
                .iter()
                .zip(&pt)
                .filter(|(a, b)| a.1 <= ADEQUATE && b.1 <= ADEQUATE)
                .map(|(a, _)| a.0)
                .fold(0.0, f64::max);
            out.measured.push(Measured::value(
                format!("largest_dt_over_tc_within_1pct_{}_{scheme}", law.name()),
                largest,
            ));
            out.measured
                .push(Measured::value(format!("order_restitution_{}_{scheme}", law.name()), slope(&pe)));
            out.measured
                .push(Measured::value(format!("order_duration_{}_{scheme}", law.name()), slope(&pt)));
        }
    }
    // The cheapest adequate setting over all lines: both errors within 1 %.
    // In the fast tier a run costs about a millisecond and settings a
    // factor of two apart in step can time the same within the noise
    // (2026-12-15: t_c/20 at 1.094 ms against t_c/10 at 1.11 ms), so a
    // setting counts as cheaper than the fastest only beyond its own
    // repeats' spread; among those within the noise of the fastest, the
    // largest step (the fewest steps) is the cheapest.
    let extra = |p: &crate::verify::work_precision::Point, k: &str| p.extra.iter().find(|e| e.0 == k).map(|e| e.1);
    let adequate: Vec<(&str, &crate::verify::work_precision::Point)> = rest
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(move |p| (l.method.as_str(), p)))
        .filter(|(_, p)| p.error <= ADEQUATE && extra(p, "duration_error").unwrap_or(f64::INFINITY) <= ADEQUATE)
        .collect();
    let fastest = adequate.iter().map(|(_, p)| p.cost_s).fold(f64::INFINITY, f64::min);
    let cheapest = adequate
        .iter()
        .filter(|(_, p)| p.cost_s - extra(p, "cost_spread_s").unwrap_or(0.0) <= fastest)
        .max_by(|a, b| {
            let (da, db) = (extra(a.1, "dt_over_tc").unwrap_or(0.0), extra(b.1, "dt_over_tc").unwrap_or(0.0));
            da.total_cmp(&db).then(b.1.cost_s.total_cmp(&a.1.cost_s))
        })
        .ok_or("no setting within 1 %")?;
    eprintln!(
        "cheapest within 1 %: {} {} ({:.3e} s)",
        cheapest.0, cheapest.1.setting, cheapest.1.cost_s
    );
    let dt_over_tc = cheapest.1.extra.iter().find(|e| e.0 == "dt_over_tc").map_or(f64::NAN, |e| e.1);
    out.measured.push(Measured::value("cheapest_within_1pct_dt_over_tc", dt_over_tc));
    out.artifacts.extend(rest.write(ctx.out, "wp_dem_step_restitution")?);
    out.artifacts.extend(dur.write(ctx.out, "wp_dem_step_duration")?);
    Ok(out)
}

// ---------------------------------------------------------------------------
// Shared by charts 4 and 5: air and glass (SCENES.md), SI.

const MU: f64 = 2e-5;
const RHO: f64 = 1.2;
const G: f64 = 9.81;

fn build(text: &str) -> Result<Simulation, String> {
    let case = Case::from_toml(text, Path::new(".")).map_err(e2s)?;
    Simulation::new(case).map_err(e2s)
}

/// A soft linear contact whose contact time is `10 dt` for mass `m` (kg):
/// the settling scene has no contacts, the law only meets the step guard.
fn soft_contact(m: f64, dt: f64) -> String {
    let e: f64 = 0.9;
    let tc = 10.0 * dt;
    let k_n = 0.5 * m * (PI * PI + e.ln().powi(2)) / (tc * tc);
    format!("contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n:e}, e_n = {e}, e_t = 0.9, mu = 0.0 }}\n")
}

/// The `[coupling]` method keys of a setting: `None` is the centroid method,
/// `Some(a)` the kernel of half-width `a` diameters.
fn method_keys(width: Option<f64>) -> String {
    match width {
        None => "method = \"centroid\"\n".into(),
        Some(a) => format!("method = \"kernel\"\nkernel_half_width = {a}\n"),
    }
}

fn width_label(width: Option<f64>) -> String {
    match width {
        None => "centroid".into(),
        Some(a) => format!("a={a}d"),
    }
}

// ---------------------------------------------------------------------------
// 4. Coupling kernel width and method.

/// Random sequential addition of spheres of diameter `d` into the cube
/// `[0, l]^3` (walls: centres at least `d/2` inside) up to solid fraction
/// `phi`: a random, homogeneous, non-overlapping arrangement.
fn random_arrangement(d: f64, l: f64, phi: f64, seed: u64) -> Vec<[f64; 3]> {
    let n = (phi * l.powi(3) / (PI / 6.0 * d.powi(3))).round() as usize;
    crate::verify::random_spheres(&mut crate::rng::Rng::new(seed), n, d, l, d, 1000 * n)
}

/// A frozen-particle scene on a closed `n^3` grid of cells `h` wide.
fn voidage_scene(xs: &[[f64; 3]], d: f64, n: usize, h: f64, width: Option<f64>) -> Result<Simulation, String> {
    let l = n as f64 * h;
    let text = format!(
        "[simulation]\nduration = 1e-4\n[particles]\ndt = 5e-6\ninitial_overlap = 0.01\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.9, e_t = 0.9, mu = 0.0 }}\n{}\
         [gas]\ncells = [{n}, {n}, {n}]\nextent = [{l:e}, {l:e}, {l:e}]\nrho = {RHO}\nmu = {MU}\ndt = 5e-5\nwalls = {{ default = \"no_slip\" }}\n\
         [coupling]\nsub_steps = 10\n{}voidage_floor = 0.001\n",
        particle_list(xs, None, d, true),
        method_keys(width.map(|a| a.max(crate::coupling::kernel::MIN_HALF_WIDTH_DIAMETERS)))
    );
    let mut sim = build(&text)?;
    // Below the case guard (`kernel_half_width >= 0.625`, where voidage
    // spikes: stability/kernel_width) the width is set after construction,
    // so that the chart shows what the guard refuses.
    if let Some(a) = width.filter(|&a| a < crate::coupling::kernel::MIN_HALF_WIDTH_DIAMETERS) {
        sim.coupling.as_mut().ok_or("coupled")?.params.method = crate::coupling::kernel::Method::Kernel { half_width_diameters: a };
    }
    Ok(sim)
}

/// Map the particles again (weights, voidage, drag) and return the cell
/// voidage the gas will see (before any floor: the floor is 0.001 here).
fn remap(sim: &mut Simulation) -> Result<Vec<f64>, String> {
    let (c, gas, dem) = (
        sim.coupling.as_mut().ok_or("coupled")?,
        sim.gas.as_mut().ok_or("gas")?,
        sim.dem.as_ref().ok_or("particles")?,
    );
    c.map(gas, dem).map_err(e2s)?;
    Ok(gas.eps_next.to_vec())
}

/// Terminal velocity of a sphere in still air with Schiller–Naumann
/// (no voidage dependence of the force), m/s, by bisection.
fn terminal_velocity_sn(d: f64) -> f64 {
    let weight = PI * d.powi(3) / 6.0 * (RHO_P - RHO) * G;
    let (mut lo, mut hi) = (1e-12, 200.0);
    for _ in 0..200 {
        let v = 0.5 * (lo + hi);
        let f = DragModel::SchillerNaumann1935.f(DragInput {
            eps: 1.0,
            re: RHO * v * d / MU,
        });
        if 3.0 * PI * MU * d * f * v > weight {
            hi = v;
        } else {
            lo = v;
        }
    }
    0.5 * (lo + hi)
}

/// One sphere released at its terminal velocity near the top of a column
/// periodic across (8 x 8 cells of 3 d), no-slip floor, outflow on top,
/// Schiller–Naumann drag, the kernel `width` (diameters; `None`: centroid),
/// with or without the self-induced correction; returns the mean settling
/// velocity over the last drag response time and its swing (max - min)
/// there, m/s, and the self-induced fraction of the slip the correction
/// estimated at the end (zero without it).
fn settle_with(width: Option<f64>, corrected: bool, d: f64, v_t: f64) -> Result<(f64, f64, f64), String> {
    let h = 3.0 * d;
    let (nxy, nz) = (8usize, 24usize);
    let (lxy, lz) = (nxy as f64 * h, nz as f64 * h);
    let tau = RHO_P * d * d / (18.0 * MU);
    let dt_gas = tau / 100.0;
    let dt = dt_gas / 10.0;
    let m = RHO_P * PI * d.powi(3) / 6.0;
    let x0 = [3.3 * h, 4.6 * h, lz - 3.0 * h];
    let text = format!(
        "[simulation]\nduration = 1.0\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, -{G}]\n{}{}\
         [gas]\ncells = [{nxy}, {nxy}, {nz}]\nextent = [{lxy:e}, {lxy:e}, {lz:e}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\ngravity = [0.0, 0.0, -{G}]\n\
         walls = {{ default = \"no_slip\", x_lo = \"periodic\", x_hi = \"periodic\", y_lo = \"periodic\", y_hi = \"periodic\" }}\npressure_tolerance = 1e-10\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"top\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{lxy:e}, {lxy:e}]\npressure = 0.0\n\
         [coupling]\ndrag = {{ model = \"schiller_naumann1935\" }}\nsub_steps = 10\nself_induced_correction = {corrected}\n{}",
        soft_contact(m, dt),
        particle_list(&[x0], Some(&[[0.0, 0.0, -v_t]]), d, false),
        method_keys(width)
    );
    let mut sim = build(&text)?;
    let n = (3.0 * tau / dt_gas).round() as usize;
    let last = (tau / dt_gas).round() as usize;
    let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for s in 0..n {
        sim.step().map_err(e2s)?;
        if s >= n - last {
            let v = -sim.dem.as_ref().unwrap().particles.v[0].z;
            sum += v;
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let x = sim.coupling.as_ref().unwrap().self_induced_x[0];
    Ok((sum / last as f64, hi - lo, x))
}

/// One settling run: width (diameters; `None`: centroid), corrected,
/// settling velocity (m/s), relative error.
type SettlingPoint = (Option<f64>, bool, f64, f64);

/// The settling runs of `wp_kernel` for one sphere (diameter `d`, m;
/// terminal velocity `v_t`, m/s), each width of `settings` as it is and
/// with the self-induced correction, into `study`: per run (width,
/// corrected, settling velocity in m/s, relative error).
fn settling_points(study: &mut Study, settings: &[Option<f64>], repeats: usize, d: f64, v_t: f64) -> Result<Vec<SettlingPoint>, String> {
    let mut out = Vec::new();
    for corrected in [false, true] {
        for &w in settings {
            let ((v, swing, x), cost) = timed(repeats, || settle_with(w, corrected, d, v_t))?;
            let err = (v - v_t).abs() / v_t;
            let method = match (w.is_none(), corrected) {
                (true, false) => "centroid",
                (false, false) => "kernel",
                (true, true) => "centroid, corrected",
                (false, true) => "kernel, corrected",
            };
            let p = study.push(method, width_label(w), cost, err);
            p.extra.push(("v_settle_m_s".into(), v));
            p.extra.push(("swing_over_v_t".into(), swing / v_t));
            p.extra.push(("self_induced_fraction".into(), x));
            eprintln!(
                "d {d:.3e} {}{}: v {v:.5e} vs {v_t:.5e} err {err:.4e} swing {:.3e} x {x:.4} cost {cost:.3}",
                width_label(w),
                if corrected { " corrected" } else { "" },
                swing / v_t
            );
            out.push((w, corrected, v, err));
        }
    }
    Ok(out)
}

/// Settling-velocity error allowed for an adequate setting, relative.
const SETTLING_TOL: f64 = 0.10;
/// Cell-voidage standard deviation allowed for an adequate setting.
const SMOOTH_TOL: f64 = 0.05;

fn kernel(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let repeats = if ctx.full { 5 } else { 3 };
    let settings: Vec<Option<f64>> = vec![None, Some(0.5), Some(0.75), Some(1.0), Some(1.5), Some(2.0), Some(3.0)];
    // (a) Voidage smoothness: a random arrangement at solid fraction 0.2 of
    // 0.85 mm spheres on 16^3 cells one diameter wide; statistics over the
    // cells at least three cells from the walls (beyond the widest kernel).
    let d = 0.85e-3;
    let (n, h) = (16usize, 0.85e-3);
    let xs = random_arrangement(d, n as f64 * h, 0.2, 7);
    let mut smooth = Study::new(
        format!(
            "Coupling kernel: cell-voidage fluctuation ({} random spheres, cells of 1 d)",
            xs.len()
        ),
        "standard deviation of the cell voidage",
    );
    let mut smooth_by: Vec<(Option<f64>, f64, f64)> = Vec::new();
    for &w in &settings {
        let mut sim = voidage_scene(&xs, d, n, h, w)?;
        let reps = 10;
        let (eps, cost) = timed(repeats, || {
            let mut e = Vec::new();
            for _ in 0..reps {
                e = remap(&mut sim)?;
            }
            Ok(e)
        })?;
        let g = sim.gas.as_ref().unwrap().grid.clone();
        let (mut s1, mut s2, mut cnt) = (0.0, 0.0, 0.0);
        g.for_each_cell(|i, j, k, c| {
            if [i, j, k].iter().all(|&q| q >= 3 && q < n as isize - 3) {
                s1 += eps[c];
                s2 += eps[c] * eps[c];
                cnt += 1.0;
            }
        });
        let mean = s1 / cnt;
        let std = (s2 / cnt - mean * mean).max(0.0).sqrt();
        // One particle moved across two cells in steps of h/20: the largest
        // change of any cell's voidage over one step.
        let mut one = voidage_scene(&[[5.0 * h, 8.37 * h, 8.61 * h]], d, n, h, w)?;
        let mut prev = remap(&mut one)?;
        let mut jump: f64 = 0.0;
        for s in 1..=40 {
            one.dem.as_mut().unwrap().particles.x[0].x = 5.0 * h + s as f64 * h / 20.0;
            let e = remap(&mut one)?;
            jump = jump.max(e.iter().zip(&prev).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
            prev = e;
        }
        let method = if w.is_none() { "centroid" } else { "kernel" };
        let p = smooth.push(method, width_label(w), cost / reps as f64, std);
        p.extra.push(("mean_voidage".into(), mean));
        p.extra.push(("max_cell_jump_per_h20".into(), jump));
        smooth_by.push((w, std, jump));
        eprintln!(
            "{}: std {std:.4e} mean {mean:.4} jump {jump:.4e} cost {:.3e}",
            width_label(w),
            cost / reps as f64
        );
    }
    // (b) Settling: Re_t = 0.1 (d = 29.33 um), cells of 3 d.
    let ds = 2.933e-5;
    let v_t = terminal_velocity_sn(ds);
    let mut settle = Study::new(
        "Coupling kernel: settling-velocity error (Re_t = 0.1, cells of 3 d)",
        "relative error of the settling velocity",
    );
    let s_settings: Vec<Option<f64>> = if ctx.full {
        vec![None, Some(0.75), Some(1.5), Some(3.0), Some(4.5), Some(6.0), Some(9.0)]
    } else {
        vec![None, Some(1.5), Some(3.0), Some(6.0)]
    };
    let s_repeats = if ctx.full { 3 } else { 1 };
    let points = settling_points(&mut settle, &s_settings, s_repeats, ds, v_t)?;
    // (c) Settling at Re_t = 3.1 (d = 100 um, cells of 3 d): the Oseen
    // weakening of the disturbance, with and without the correction.
    let d3 = 1.0e-4;
    let v_t3 = terminal_velocity_sn(d3);
    let mut settle3 = Study::new(
        format!(
            "Coupling kernel: settling-velocity error (Re_t = {:.1}, cells of 3 d)",
            RHO * v_t3 * d3 / MU
        ),
        "relative error of the settling velocity",
    );
    let points3 = settling_points(&mut settle3, &[None, Some(1.5), Some(3.0)], s_repeats, d3, v_t3)?;
    let tag = |w: Option<f64>| match w {
        None => "centroid".to_string(),
        Some(a) => format!("kernel_{}", a.to_string().replace('.', "p")),
    };
    for &(w, std, jump) in &smooth_by {
        if matches!(w, Some(1.5) | Some(3.0)) {
            out.measured.push(Measured::value(format!("eps_std_{}", tag(w)), std));
        }
        if w == Some(1.5) {
            out.measured.push(Measured::value(format!("eps_jump_{}", tag(w)), jump));
        }
        if w.is_none() {
            // The centroid moves a whole particle volume between two cells.
            let vp_over_vc = PI / 6.0 * (d / h).powi(3);
            out.measured.push(Measured::against(
                "eps_jump_centroid",
                jump,
                vp_over_vc,
                "one particle volume over one cell volume, (pi/6) (d/h)^3",
            ));
        }
    }
    let against_v_t = |name: String, v: f64, v_t: f64| {
        Measured::against(
            name,
            v,
            v_t,
            "terminal velocity from the force balance with Schiller-Naumann in unbounded still air",
        )
    };
    for (prefix, corrected) in [("v_settle", false), ("v_settle_corrected", true)] {
        for &(w, _, v, _) in points.iter().filter(|p| p.1 == corrected) {
            if matches!(w, None | Some(1.5) | Some(3.0) | Some(6.0)) {
                out.measured.push(against_v_t(format!("{prefix}_{}", tag(w)), v, v_t));
            }
        }
    }
    for &(w, _, v, _) in points3.iter().filter(|p| p.1) {
        out.measured
            .push(against_v_t(format!("v_settle_re3_corrected_{}", tag(w)), v, v_t3));
    }
    // The cheapest adequate settings (stated tolerances).
    let cheap_s = smooth.cheapest_within(0.0, 0.0, SMOOTH_TOL).map(|(_, p)| p.setting.clone());
    let cheap_v = settle.cheapest_within(0.0, 0.0, SETTLING_TOL).map(|(_, p)| p.setting.clone());
    eprintln!("cheapest smooth (std <= {SMOOTH_TOL}): {cheap_s:?}; cheapest settling (err <= {SETTLING_TOL}): {cheap_v:?}");
    // The narrowest kernel (width, error) within `tol`.
    let narrowest = |v: &mut dyn Iterator<Item = (Option<f64>, f64)>, tol: f64| {
        v.filter(|s| s.1 <= tol).filter_map(|s| s.0).fold(f64::INFINITY, f64::min)
    };
    out.measured.push(Measured::value(
        "narrowest_adequate_width_smoothness",
        narrowest(&mut smooth_by.iter().map(|s| (s.0, s.1)), SMOOTH_TOL),
    ));
    for (name, corrected) in [
        ("narrowest_adequate_width_settling", false),
        ("narrowest_adequate_width_settling_corrected", true),
    ] {
        let errs = &mut points.iter().filter(|p| p.1 == corrected).map(|p| (p.0, p.3));
        out.measured.push(Measured::value(name, narrowest(errs, SETTLING_TOL)));
    }
    out.artifacts.extend(smooth.write(ctx.out, "wp_kernel_smoothness")?);
    out.artifacts.extend(settle.write(ctx.out, "wp_kernel_settling")?);
    out.artifacts.extend(settle3.write(ctx.out, "wp_kernel_settling_re3")?);
    Ok(out)
}

// ---------------------------------------------------------------------------
// 5. DEM sub-steps per gas step and stiffness softening.

/// Column cross-section (m, 2 x 2 gas cells of 2.5 mm) and height (m, 24 cells).
const BED_L: f64 = 5e-3;
const BED_LZ: f64 = 60e-3;
const BED_NZ: usize = 24;
const BED_E_N: f64 = 0.96;

/// The linear law's pair contact time at stiffness `k_n` (N/m), 0.85 mm glass, s.
fn bed_t_c(k_n: f64) -> f64 {
    let m_ab = 0.5 * RHO_P * PI / 6.0 * D.powi(3);
    LinearSpringDashpot::new(k_n, BED_E_N, 0.33, 0.15).contact_time(m_ab, 0.0, 0.0)
}

/// The fluidisation column with the particles `init` (a `[[particles.init]]`
/// block), stiffness `k_n`, DEM step `dt` and `sub_steps` per gas step.
fn bed_scene(init: &str, k_n: f64, dt: f64, sub_steps: usize, nz: usize) -> Result<Simulation, String> {
    let dt_gas = dt * sub_steps as f64;
    let (l, lz) = (BED_L, BED_LZ);
    let text = format!(
        "[simulation]\nduration = 10.0\nseed = 2\n[particles]\ndt = {dt:e}\ngravity = [0.0, 0.0, -{G}]\ninitial_overlap = 0.05\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n}, e_n = {BED_E_N}, e_t = 0.33, mu = 0.15 }}\n\
         wall_contact = {{ model = \"linear_spring_dashpot\", k_n = {k_n}, e_n = 0.86, e_t = 0.33, mu = 0.0 }}\n\
         walls = [{{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [{l}, {l}, {lz}] }}]\n{init}\
         [gas]\ncells = [2, 2, {nz}]\nextent = [{l}, {l}, {lz}]\nrho = {RHO}\nmu = {MU}\ndt = {dt_gas:e}\ngravity = [0.0, 0.0, -{G}]\n\
         walls = {{ default = \"free_slip\" }}\n\
         [[gas.patches]]\nkind = \"inflow\"\nname = \"inlet\"\nside = \"z_lo\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\nsuperficial_velocity = 0.0\n\
         [[gas.patches]]\nkind = \"outflow\"\nname = \"outlet\"\nside = \"z_hi\"\nlo = [0.0, 0.0]\nhi = [{l}, {l}]\npressure = 0.0\n\
         [coupling]\nsub_steps = {sub_steps}\nkernel_half_width = 1.5\n"
    );
    build(&text)
}

fn set_inflow(sim: &mut Simulation, u: f64) {
    let gas = sim.gas.as_mut().unwrap();
    if let crate::grid::PatchKind::Inflow { velocity, .. } = &mut gas.bc.patches[0].kind {
        *velocity = u;
    }
}

/// The poured bed every setting starts from.
struct Poured {
    xs: Vec<[f64; 3]>,
    /// Voidage from the bed height (the 1 % highest tops ignored).
    eps_bed: f64,
    /// Voidage of the bed's interior: the spheres whose centres lie more
    /// than two diameters above the floor and below the top, over that
    /// slab's volume (Ergun's reference; the rough top and the floor layer
    /// are left out).
    eps_interior: f64,
    /// Bed weight per area less buoyancy, Pa.
    weight: f64,
    /// Ergun's U_mf at `eps_interior`, m/s.
    u_ergun: f64,
    h_bed: f64,
    cost_s: f64,
}

/// Pour `n` beads from a loose lattice at the riser's stiffness (1600 N/m,
/// t_c/10, 10 sub-steps) and let them settle for 0.15 s without flow.
fn pour(n: usize) -> Result<Poured, String> {
    let t0 = std::time::Instant::now();
    let k_n = 1600.0;
    let dt = bed_t_c(k_n) / 10.0;
    let init = format!(
        "[[particles.init]]\nkind = \"lattice\"\nmin = [0.0, 0.0, 0.0]\nmax = [{BED_L}, {BED_L}, {BED_LZ}]\nspacing = 1.0e-3\ndiameter = {D:e}\njitter = 0.5\ncount = {n}\n"
    );
    let mut sim = bed_scene(&init, k_n, dt, 10, BED_NZ)?;
    if sim.dem.as_ref().unwrap().particles.len() != n {
        return Err("the lattice did not hold the particles".into());
    }
    let steps = (0.15 / (10.0 * dt)).round() as usize;
    for _ in 0..steps {
        sim.step().map_err(e2s)?;
    }
    let p = &sim.dem.as_ref().unwrap().particles;
    let xs: Vec<[f64; 3]> = p.x.iter().map(|x| [x.x, x.y, x.z]).collect();
    let mut tops: Vec<f64> = p.x.iter().map(|x| x.z + 0.5 * D).collect();
    tops.sort_by(f64::total_cmp);
    let h_bed = tops[tops.len() - 1 - n / 100]; // the 1 % highest ignored
    let vol_p: f64 = p.radius.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
    let eps_bed = 1.0 - vol_p / (BED_L * BED_L * h_bed);
    let eps_interior = crate::verify::interior_voidage(p, BED_L * BED_L, h_bed, D);
    let m_p: f64 = p.mass.iter().sum();
    let weight = m_p * G * (1.0 - RHO / RHO_P) / (BED_L * BED_L);
    let u_ergun = crate::verify::ergun_u_mf(eps_interior, D, RHO, MU, RHO_P, G);
    Ok(Poured {
        xs,
        eps_bed,
        eps_interior,
        weight,
        u_ergun,
        h_bed,
        cost_s: t0.elapsed().as_secs_f64(),
    })
}

/// What one fluidisation run gave.
#[derive(Clone)]
struct Fluid {
    /// Packed-bed error: mean relative deviation of the interior pressure
    /// gradient from the drag law's, over the samples with U in
    /// [0.3, 0.6] U_mf (Ergun).
    dp_error: f64,
    /// U_mf from the curve: the fixed-bed fit meets the fluidised plateau, m/s.
    u_mf: f64,
    /// The plateau (mean dp for U in [1.4, 2.0] U_mf), Pa.
    plateau: f64,
    /// The walls' mean z force on the beads over the plateau's samples
    /// (`Dem::wall_impulse`; the side walls are frictionless, so the floor's),
    /// over the bed weight.
    floor_share: f64,
    curve: Vec<(f64, f64)>,
}

/// The inflow ramp of [`fluidise`] (and [`hold_floor`]'s rate): from 0 to
/// `RAMP_TOP` U_mf (Ergun) over `RAMP_S` seconds.
const RAMP_S: f64 = 0.3;
const RAMP_TOP: f64 = 2.1;

/// The poured bed's scene at stiffness `k_n`, DEM step `dt`, `sub_steps`
/// per gas step and `nz` gas cells along z, after 0.02 s at rest to
/// re-settle at that stiffness (the start of [`fluidise`] and
/// [`hold_floor`]).
fn rested(bed: &Poured, k_n: f64, dt: f64, sub_steps: usize, nz: usize) -> Result<Simulation, String> {
    let mut sim = bed_scene(&particle_list(&bed.xs, None, D, false), k_n, dt, sub_steps, nz)?;
    let dt_gas = dt * sub_steps as f64;
    for _ in 0..(0.02 / dt_gas).round() as usize {
        sim.step().map_err(e2s)?;
    }
    Ok(sim)
}

/// From the poured bed, on a gas grid of `nz` cells along z (the pour's is
/// [`BED_NZ`]): stiffness `k_n`, `sub_steps`, DEM step `dt` (t_c/10); 0.02 s
/// at rest to re-settle at the new stiffness, then the superficial inflow
/// rises linearly from 0 to 2.1 U_mf (Ergun) over 0.3 s.
fn fluidise(bed: &Poured, k_n: f64, sub_steps: usize, dt: f64, nz: usize) -> Result<Fluid, String> {
    let mut sim = rested(bed, k_n, dt, sub_steps, nz)?;
    let dt_gas = dt * sub_steps as f64;
    let (t_ramp, u_max) = (RAMP_S, RAMP_TOP * bed.u_ergun);
    let n_ramp = (t_ramp / dt_gas).round() as usize;
    let sample = 5e-4;
    let mut next = sample;
    let h = BED_LZ / nz as f64;
    // Interior planes: the cell centres k1 = 1 and k2 at 70 % of the bed height.
    let (k1, k2) = (1isize, ((0.7 * bed.h_bed / h - 0.5).floor() as isize).max(2));
    let mut curve = Vec::new();
    // (time, wall impulse) at the first and the last plateau sample.
    let mut floor: Option<((f64, f64), (f64, f64))> = None;
    let (mut dp_err_sum, mut dp_err_n) = (0.0, 0.0);
    for s in 0..n_ramp {
        let u = u_max * (s + 1) as f64 / n_ramp as f64;
        set_inflow(&mut sim, u);
        sim.step().map_err(e2s)?;
        let t = (s + 1) as f64 * dt_gas;
        if t + 1e-12 < next {
            continue;
        }
        next += sample;
        let gas = sim.gas.as_ref().unwrap();
        let g = &gas.grid;
        let mean_p = |k: isize| crate::verify::plane_mean_pressure(gas, k);
        // The gas's whole force on the beads per area, as in
        // coupling/min_fluidisation.
        let dp = crate::verify::bed_pressure_drop(gas);
        curve.push((u, dp));
        if u >= 1.4 * bed.u_ergun && u <= 2.0 * bed.u_ergun {
            let now = (t, sim.dem.as_ref().unwrap().wall_impulse[2]);
            floor = Some((floor.map_or(now, |f| f.0), now));
        }
        if u >= 0.3 * bed.u_ergun && u <= 0.6 * bed.u_ergun {
            let dpdz = (mean_p(k1) - mean_p(k2)) / ((k2 - k1) as f64 * h) - RHO * G;
            let (mut se, mut ne) = (0.0, 0.0);
            g.for_each_cell(|_, _, k, c| {
                if k >= k1 && k <= k2 {
                    se += gas.eps[c];
                    ne += 1.0;
                }
            });
            let eps = se / ne;
            let f = DragModel::Beetstra2007.f(DragInput { eps, re: RHO * u * D / MU });
            let law = 18.0 * MU * (1.0 - eps) * f * u / (eps * D * D);
            dp_err_sum += (dpdz - law) / law;
            dp_err_n += 1.0;
        }
    }
    // Fixed-bed branch: least squares dp = a U + b U^2 over the samples
    // before dp first reaches 0.7 W/A.
    let n_fixed = curve.iter().position(|s| s.1 >= 0.7 * bed.weight).unwrap_or(curve.len());
    let (mut s22, mut s23, mut s33, mut s2y, mut s3y) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(u, dp) in &curve[..n_fixed] {
        s22 += u * u;
        s23 += u * u * u;
        s33 += u * u * u * u;
        s2y += u * dp;
        s3y += u * u * dp;
    }
    let det = s22 * s33 - s23 * s23;
    let a = (s2y * s33 - s3y * s23) / det;
    let b = (s22 * s3y - s23 * s2y) / det;
    let pl: Vec<f64> = curve
        .iter()
        .filter(|s| s.0 >= 1.4 * bed.u_ergun && s.0 <= 2.0 * bed.u_ergun)
        .map(|s| s.1)
        .collect();
    if pl.is_empty() || dp_err_n == 0.0 {
        return Err("no plateau or packed-bed samples".into());
    }
    let plateau = pl.iter().sum::<f64>() / pl.len() as f64;
    let floor_share = match floor {
        Some((a, b)) if b.0 > a.0 => (b.1 - a.1) / (b.0 - a.0) / (BED_L * BED_L) / bed.weight,
        _ => 0.0,
    };
    let u_mf = if b.abs() > 1e-12 {
        (-a + (a * a + 4.0 * b * plateau).sqrt()) / (2.0 * b)
    } else {
        plateau / a
    };
    Ok(Fluid {
        dp_error: (dp_err_sum / dp_err_n).abs(),
        u_mf,
        plateau,
        floor_share,
        curve,
    })
}

/// The floor's share of the bed weight under a held fluidising inflow, with
/// its standard error: from the poured bed (k_n = 1600 N/m, 10 sub-steps)
/// on `nz` z cells, 0.02 s at rest, the inflow ramped to 1.7 U_mf (Ergun)
/// at [`fluidise`]'s rate, 0.2 s to settle into the fluidised state, then
/// batches of 0.1 s (two thirds of the slugging period, about 0.15 s) for
/// `t_hold` s: the floor's mean force over each batch (the change of the
/// walls' z impulse; the side walls are frictionless), over the weight.
/// Returns (mean, standard error of the mean, the batches).
///
/// Why held: the fluidised bed slugs, and the floor carries it in bursts;
/// [`fluidise`]'s plateau window (1.4 to 2.0 U_mf of a rising inflow,
/// 0.086 s) holds less than one period, so its floor mean depends on where
/// the window falls in the cycle (single batches of 0.1 s range from 0.9 %
/// to 5.5 % of the weight in the 800-bead bed).
fn hold_floor(bed: &Poured, nz: usize, t_hold: f64) -> Result<(f64, f64, Vec<f64>), String> {
    let (k_n, subs, batch, f_hold) = (1600.0, 10, 0.1, 1.7);
    let n_batches = (t_hold / batch).round() as usize;
    if n_batches < 2 {
        return Err(format!("a hold of {t_hold} s gives fewer than two floor batches of {batch} s"));
    }
    let dt = bed_t_c(k_n) / 10.0;
    let dt_gas = subs as f64 * dt;
    let mut sim = rested(bed, k_n, dt, subs, nz)?;
    let steps = |sim: &mut Simulation, n: usize| -> Result<(), String> {
        for _ in 0..n {
            sim.step().map_err(e2s)?;
        }
        Ok(())
    };
    let u_hold = f_hold * bed.u_ergun;
    let n_ramp = (RAMP_S * f_hold / RAMP_TOP / dt_gas).round() as usize;
    for s in 0..n_ramp {
        set_inflow(&mut sim, u_hold * (s + 1) as f64 / n_ramp as f64);
        sim.step().map_err(e2s)?;
    }
    steps(&mut sim, (0.2 / dt_gas).round() as usize)?;
    let n_b = (batch / dt_gas).round() as usize;
    let mut shares = Vec::with_capacity(n_batches);
    let mut last = sim.dem.as_ref().unwrap().wall_impulse[2];
    for _ in 0..n_batches {
        steps(&mut sim, n_b)?;
        let now = sim.dem.as_ref().unwrap().wall_impulse[2];
        shares.push((now - last) / (n_b as f64 * dt_gas) / (BED_L * BED_L) / bed.weight);
        last = now;
    }
    let n = n_batches as f64;
    let mean = shares.iter().sum::<f64>() / n;
    let var = shares.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Ok((mean, (var / n).sqrt(), shares))
}

/// Relative error allowed of an adequate setting beyond the finest's error.
const BED_TOL: f64 = 0.05;

fn substeps_stiffness(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    // Full: 800 beads (a bed about 18 mm deep), four stiffnesses and four
    // sub-step counts; fast: 400 beads (about 9 mm), two stiffnesses and
    // two sub-step counts, one setting shared.
    let (n, stiff, subs): (usize, Vec<f64>, Vec<usize>) = if ctx.full {
        (800, vec![400.0, 1600.0, 6400.0, 25600.0], vec![1, 5, 10, 50])
    } else {
        (400, vec![400.0, 1600.0], vec![10, 50])
    };
    let bed = pour(n)?;
    eprintln!(
        "poured {n}: eps {:.4} (from the height; interior {:.4}) h {:.4e} W/A {:.2} U_ergun {:.4} ({:.1} s)",
        bed.eps_bed, bed.eps_interior, bed.h_bed, bed.weight, bed.u_ergun, bed.cost_s
    );
    let mut dp_study = Study::new(
        format!("Sub-steps and stiffness: packed-bed pressure gradient ({n} beads, from one poured bed)"),
        "relative error against the drag law",
    );
    let mut mf_study = Study::new(
        format!("Sub-steps and stiffness: U_mf from the fluidisation curve ({n} beads)"),
        "relative error of U_mf against Ergun",
    );
    let mut csv = String::from("setting,U_m_s,dp_Pa\n");
    let mut floor_csv = String::from("cell_height_z_m,floor_share_of_weight,standard_error,batches_of_0.1s\n");
    // (line, label, k_n, sub-steps). The stiffness line at a fixed gas step
    // (t_c(400 N/m)/2): sub-steps 5, 10, 20, 40 keep the DEM step at t_c/10
    // as k_n rises by 4. The sub-step line at the riser's k_n = 1600 N/m, DEM
    // step t_c/10 (its n = 10 is the stiffness line's k_n = 1600: run once).
    let mut settings: Vec<(&str, String, f64, usize)> = Vec::new();
    for &k_n in &stiff {
        let sub = (5.0 * (k_n / 400.0).sqrt()).round() as usize;
        settings.push(("stiffness", format!("k_n={k_n}"), k_n, sub));
    }
    for &sub in &subs {
        settings.push(("sub-steps", format!("n={sub}"), 1600.0, sub));
    }
    // (line, label, cost, packed-bed error, U_mf error, plateau error)
    let mut runs: Vec<(String, String, f64, f64, f64, f64)> = Vec::new();
    // Runs already made, by (k_n, sub-steps): their cost (s) and result.
    let mut done: Vec<((f64, usize), (f64, Fluid))> = Vec::new();
    for (line, label, k_n, sub) in settings {
        let (cost, f) = match done.iter().find(|d| d.0 == (k_n, sub)) {
            Some(d) => d.1.clone(),
            None => {
                let dt = bed_t_c(k_n) / 10.0;
                let (f, cost) = timed(1, || fluidise(&bed, k_n, sub, dt, BED_NZ))?;
                done.push(((k_n, sub), (cost, f.clone())));
                (cost, f)
            }
        };
        let Fluid {
            dp_error,
            u_mf,
            plateau,
            floor_share,
            curve,
        } = f;
        let mf_err = (u_mf - bed.u_ergun).abs() / bed.u_ergun;
        let pl_err = (plateau - bed.weight) / bed.weight;
        eprintln!(
            "{line} {label}: dp err {dp_error:.4e} U_mf {u_mf:.4} ({mf_err:.4e}) plateau {plateau:.2} ({pl_err:+.3e}) floor {floor_share:.3e} of the weight, cost {cost:.2} s"
        );
        for &(u, dp) in &curve {
            let _ = writeln!(csv, "{line} {label},{u:.5},{dp:.4}");
        }
        let p = dp_study.push(line, label.clone(), cost, dp_error);
        p.extra.push(("k_n".into(), k_n));
        p.extra.push(("sub_steps".into(), sub as f64));
        let p = mf_study.push(line, label.clone(), cost, mf_err);
        p.extra.push(("k_n".into(), k_n));
        p.extra.push(("sub_steps".into(), sub as f64));
        p.extra.push(("u_mf".into(), u_mf));
        p.extra.push(("plateau_error".into(), pl_err));
        p.extra.push(("floor_share".into(), floor_share));
        runs.push((line.into(), label, cost, dp_error, mf_err, pl_err));
    }
    // The finest: the stiffest bed (a DEM step of t_c/10 at 25,600 N/m is
    // the smallest step of the sweep); fast tier: k_n = 1600, 10 sub-steps.
    let finest = runs
        .iter()
        .find(|r| r.1 == "k_n=25600")
        .or_else(|| runs.iter().find(|r| r.1 == "k_n=1600"))
        .cloned()
        .ok_or("no finest run")?;
    let dp_max = runs.iter().map(|r| r.3).fold(0.0, f64::max);
    let mf_max = runs.iter().map(|r| r.4).fold(0.0, f64::max);
    let dp_spread = runs.iter().map(|r| (r.3 - finest.3).abs()).fold(0.0, f64::max);
    let mf_spread = runs.iter().map(|r| (r.4 - finest.4).abs()).fold(0.0, f64::max);
    let cheap_dp = dp_study
        .cheapest_within(finest.3, 0.0, BED_TOL)
        .map(|(l, p)| format!("{l} {}", p.setting));
    let cheap_mf = mf_study
        .cheapest_within(finest.4, 0.0, BED_TOL)
        .map(|(l, p)| format!("{l} {}", p.setting));
    eprintln!(
        "finest {} {}: cheapest dp {cheap_dp:?}, cheapest U_mf {cheap_mf:?}",
        finest.0, finest.1
    );
    out.measured.push(Measured::value("packed_bed_error_max", dp_max));
    out.measured.push(Measured::value("u_mf_error_max", mf_max));
    out.measured.push(Measured::value("packed_bed_error_spread", dp_spread));
    out.measured.push(Measured::value("u_mf_error_spread", mf_spread));
    let pl_max = runs.iter().map(|r| r.5.abs()).fold(0.0, f64::max);
    out.measured.push(Measured::value("plateau_error_max", pl_max));
    // The floor's share under a held fluidising inflow against the gas
    // grid (the same poured bed, k_n = 1600 N/m, 10 sub-steps; z cells of
    // 2.5 and 1.25 mm). A discretisation error falls with them, at first
    // order as fast as the cell height; physics (the floor carrying the
    // bed) would not fall at all.
    let t_hold = if ctx.full { 1.5 } else { 0.8 };
    let (coarse, coarse_se, cb) = hold_floor(&bed, BED_NZ, t_hold)?;
    let (fine, fine_se, fb) = hold_floor(&bed, 2 * BED_NZ, t_hold)?;
    let h = BED_LZ / BED_NZ as f64;
    let ratio = fine / coarse;
    let ratio_se = ratio * ((coarse_se / coarse).powi(2) + (fine_se / fine).powi(2)).sqrt();
    eprintln!(
        "floor share held at 1.7 U_mf ({} batches of 0.1 s): {coarse:.4e} +- {coarse_se:.1e} on {:.2} mm cells, {fine:.4e} +- {fine_se:.1e} on {:.3} mm; ratio {ratio:.3} +- {ratio_se:.3}",
        cb.len(),
        h * 1e3,
        0.5 * h * 1e3
    );
    for (hz, m, se, b) in [(h, coarse, coarse_se, &cb), (0.5 * h, fine, fine_se, &fb)] {
        let batches: Vec<String> = b.iter().map(|v| format!("{v:.5e}")).collect();
        let _ = writeln!(floor_csv, "{hz:.5e},{m:.5e},{se:.5e},{}", batches.join(" "));
    }
    out.measured
        .push(Measured::value("floor_share_refinement_excess_se", (ratio - 0.5) / ratio_se));
    out.measured
        .push(Measured::value("floor_share_refinement_fall_se", (1.0 - ratio) / ratio_se));
    // The softest bed's cost against the finest's: printed, not checked
    // (timings on a shared machine are too noisy for a test).
    if let Some(soft) = runs.iter().find(|r| r.1 == "k_n=400") {
        eprintln!("cost ratio softest/finest: {:.3}", soft.2 / finest.2);
    }
    out.artifacts.extend(dp_study.write(ctx.out, "wp_substeps_stiffness_packed_bed")?);
    out.artifacts.extend(mf_study.write(ctx.out, "wp_substeps_stiffness_u_mf")?);
    let path = ctx.out.join("wp_substeps_stiffness_curves.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(e2s)?;
    out.artifacts.push(path);
    let path = ctx.out.join("wp_substeps_stiffness_floor_share.csv");
    crate::output::write_atomic(&path, floor_csv.as_bytes()).map_err(e2s)?;
    out.artifacts.push(path);
    Ok(out)
}
