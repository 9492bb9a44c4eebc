//! Stability limits found by bisection of runs and compared with theory
//! (issue 7). Each check runs a scene at a step beyond what the case guards
//! accept (the field is set after construction), so the limit itself can be
//! found; the guards stay where they are and the margin is recorded.
//!
//! ## DEM step on a dense packing (`stability_dem_step`)
//! A simple cubic lattice of 8 x 8 x 8 undamped (e_n = e_t = 1) spheres of
//! 1 mm, pre-compressed by 1 % of a diameter between neighbours and against
//! the six walls (in equilibrium: every contact carries the same force), no
//! gravity, small random velocities (1 mm/s). Every
//! particle keeps its six contacts. Without friction the lattice is three
//! families of chains of masses `m` and springs `k_n` held between walls,
//! whose highest mode is `omega_max = 2 sqrt(k/m) sin(N pi / (2 (N + 1)))`
//! (N = 8); velocity Verlet is stable for `omega_max dt < 2`. With friction
//! (tangential springs `k_t`, here 2/7 k_n) a sticking lattice's highest
//! mode would be the alternating rotation of neighbours about one axis, four
//! contacts each sheared by `2 R theta`: `omega_rot^2 = 20 k_t / m`; but the
//! shear is capped by Coulomb sliding at `mu F_n`, small at this
//! pre-compression, so the chains' limit applies (the sticking estimate is
//! recorded beside it in the CSV).
//! The limits are quoted as `dt / t_c` with the pair contact time
//! `t_c = pi sqrt(m_ab / k_n)`, `m_ab = m/2`.
//!
//! Out of equilibrium (walls overlapped by a quarter of the neighbours'
//! overlap) the contacts oscillate close to opening, and the windowed
//! scheme fails early; the same bisection with the window's partial-contact
//! branch turned off (`windowed_no_partial`, [`crate::dem::Dem::partial_window`])
//! shows that this branch is the cause.
//!
//! A run is unstable when it stops (runaway overlap, non-finite state) or
//! its kinetic energy exceeds 100 times the largest value of its first 200
//! steps within 3000 steps; the bisection brackets the limit to 0.5 %.

use super::registry::CheckFn;
use super::{CheckContext, CheckOutput, Measured};
use crate::case::Case;
use crate::dem::MAX_DT_OVER_TC;
use crate::simulation::Simulation;
use std::f64::consts::PI;
use std::fmt::Write;
use std::path::Path;

pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![("stability_dem_step", dem_step as CheckFn)]
}

const D: f64 = 1e-3;
const RHO: f64 = 2500.0;
const K_N: f64 = 1000.0;
const N: usize = 8;

fn mass() -> f64 {
    RHO * PI / 6.0 * D * D * D
}

/// Pair contact time of the undamped law, s.
fn t_c() -> f64 {
    PI * (0.5 * mass() / K_N).sqrt()
}

/// The lattice with friction `mu` and integration `scheme`, stepped at `f t_c`.
fn lattice(mu: f64, scheme: &str, f: f64, wall: f64) -> Result<Simulation, String> {
    // Neighbours overlap by D - s; the walls by `wall` times that (1: every
    // contact carries the same force and the lattice starts in equilibrium).
    let s = 0.99 * D;
    let first = 0.5 * D - wall * (D - s);
    let l = 2.0 * first + (N - 1) as f64 * s;
    // `windowed_no_partial`: the windowed scheme without the window's
    // partial-contact branch (a diagnostic, `Dem::partial_window`).
    let integration = if scheme == "windowed_no_partial" { "windowed" } else { scheme };
    let mut rng = crate::rng::Rng::new(11);
    let (mut xs, mut vs) = (Vec::new(), Vec::new());
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                xs.push([i, j, k].map(|c| first + c as f64 * s));
                vs.push([(); 3].map(|_| rng.range(-1e-3, 1e-3)));
            }
        }
    }
    let text = format!(
        "[simulation]\nduration = 1.0\nseed = 5\n[particles]\ndt = {:e}\ninitial_overlap = 0.03\nmax_overlap = 0.5\ncontact_integration = \"{integration}\"\n\
         contact = {{ model = \"linear_spring_dashpot\", k_n = {K_N}, e_n = 1.0, e_t = 1.0, mu = {mu} }}\n\
         walls = [{{ kind = \"box\", min = [0.0, 0.0, 0.0], max = [{l:e}, {l:e}, {l:e}] }}]\n{}",
        0.05 * t_c(),
        super::particle_list(&xs, Some(&vs), D, false),
    );
    let case = Case::from_toml(&text, Path::new(".")).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(case).map_err(|e| e.to_string())?;
    let dem = sim.dem.as_mut().ok_or("lattice has particles")?;
    // Past the case guard (t_c/5) on purpose: the limit itself is sought.
    dem.dt = f * t_c();
    dem.partial_window = scheme != "windowed_no_partial";
    dem.prime();
    Ok(sim)
}

/// Whether the lattice run at `f t_c` stays bounded.
fn stable(mu: f64, scheme: &str, f: f64, wall: f64) -> Result<bool, String> {
    let mut sim = lattice(mu, scheme, f, wall)?;
    let dem = sim.dem.as_mut().unwrap();
    let mut ref_ke: f64 = 0.0;
    for step in 0..3000 {
        if dem.step().is_err() {
            return Ok(false);
        }
        let ke = dem.particles.kinetic_energy();
        if !ke.is_finite() {
            return Ok(false);
        }
        if step < 200 {
            ref_ke = ref_ke.max(ke);
        } else if ke > 100.0 * ref_ke {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Bisection of the stable `dt / t_c` in `[lo, hi]` (lo stable, hi not).
fn limit(mu: f64, scheme: &str, wall: f64, mut lo: f64, mut hi: f64) -> Result<f64, String> {
    if !stable(mu, scheme, lo, wall)? {
        return Err(format!("dt = {lo} t_c is already unstable (mu {mu}, {scheme})"));
    }
    if stable(mu, scheme, hi, wall)? {
        return Err(format!("dt = {hi} t_c is still stable (mu {mu}, {scheme})"));
    }
    while hi - lo > 0.005 * lo {
        let mid = 0.5 * (lo + hi);
        if stable(mu, scheme, mid, wall)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

fn dem_step(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let mut out = CheckOutput::default();
    let m = mass();
    let tc = t_c();
    let chain = 2.0 * (K_N / m).sqrt() * (N as f64 * PI / (2.0 * (N as f64 + 1.0))).sin();
    let theory = 2.0 / chain / tc;
    // With friction the counter-rotation mode (omega^2 = 20 k_t / m) would
    // be the highest while the contacts stick; at 1 % pre-compression the
    // Coulomb limit mu F_n caps its shear long before it can grow (the
    // contacts slide and dissipate), so the chains set the limit again. The
    // sticking estimate is written to the CSV for comparison.
    let k_t = crate::closures::contact::LinearSpringDashpot::new(K_N, 1.0, 1.0, 0.3).k_t;
    let rot = (20.0 * k_t / m).sqrt();
    let sticking_rotation = 2.0 / chain.max(rot) / tc;
    let mut csv =
        format!("# sticking counter-rotation estimate: {sticking_rotation:.5} t_c\nsetting,integration,limit_dt_over_tc,theory\n");
    let mut guard: f64 = f64::INFINITY;
    // (friction, wall overlap over the neighbours' overlap, name). The last
    // is the lattice out of equilibrium (walls overlapped by a quarter as
    // much): it oscillates with amplitudes near the overlaps, so contacts
    // come close to opening; the linear theory is unchanged.
    for (mu, wall, tag) in [(0.0, 1.0, "frictionless"), (0.3, 1.0, "friction"), (0.0, 0.25, "oscillating")] {
        for scheme in ["windowed", "classic"] {
            let found = limit(mu, scheme, wall, 0.2, 0.8)?;
            let _ = writeln!(csv, "{tag},{scheme},{found:.5},{theory:.5}");
            out.measured.push(Measured::against(
                format!("dem_step_limit_{tag}_{scheme}"),
                found,
                theory,
                "velocity Verlet on the chains' highest mode: 2/omega_max over t_c",
            ));
            guard = guard.min(found);
        }
    }
    // The windowed scheme without its partial-contact branch, on the
    // oscillating lattice: frictionless and undamped, it differs from the
    // classic scheme only in that branch, so meeting the theory here shows
    // that the branch is what lowers the windowed limit there.
    let found = limit(0.0, "windowed_no_partial", 0.25, 0.2, 0.8)?;
    let _ = writeln!(csv, "oscillating,windowed_no_partial,{found:.5},{theory:.5}");
    out.measured.push(Measured::against(
        "dem_step_limit_oscillating_windowed_no_partial",
        found,
        theory,
        "velocity Verlet on the chains' highest mode: 2/omega_max over t_c",
    ));
    out.measured.push(Measured::value("guard_margin", guard / MAX_DT_OVER_TC));
    let path = ctx.out.join("dem_step_limits.csv");
    std::fs::create_dir_all(ctx.out).map_err(|e| e.to_string())?;
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    Ok(out)
}
