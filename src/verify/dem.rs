//! DEM verification checks: binary collisions against the analytic solution
//! of the linear law, oblique impacts against the model's own converged
//! solution and the closed-form gross-sliding result, a bouncing ball, a
//! settled packing, and thread/re-sort invariance.

use super::registry::CheckFn;
use super::{CheckContext, CheckOutput, Measured};
use crate::case::{Case, ContactIntegration, ContactSpec, InitSpec, ParticleSpec};
use crate::closures::contact::{LinearSpringDashpot, Vec3};
use crate::dem::Dem;
use crate::output::plot::{Plot, Series, Style};
use std::f64::consts::PI;
use std::fmt::Write as _;

/// The DEM checks, by name.
pub fn checks() -> Vec<(&'static str, CheckFn)> {
    vec![
        ("dem_head_on", head_on),
        ("dem_wall_normal", wall_normal),
        ("dem_oblique", oblique),
        ("dem_bounce", bounce),
        ("dem_packing", packing),
        ("dem_invariance", invariance),
        ("dem_liggghts_collisions", liggghts_collisions),
        ("dem_packing_liggghts", packing_liggghts),
    ]
}

fn load(ctx: &CheckContext) -> Result<Case, String> {
    Case::from_file(&ctx.dir.join("case.toml")).map_err(|e| e.to_string())
}

fn linear_params(s: &ContactSpec) -> Result<(f64, f64, f64, f64), String> {
    match *s {
        ContactSpec::LinearSpringDashpot { k_n, e_n, e_t, mu } => Ok((k_n, e_n, e_t, mu)),
        _ => Err("this check needs the linear spring-dashpot law".into()),
    }
}

/// Start phases per setting: the contact starts at these fractions of a step
/// (offset by the 2 µm of the smallest gap).
const PHASES: usize = 8;

/// Result of one two-body collision.
#[derive(Debug, Clone, Copy)]
pub struct Collision {
    /// Normal restitution measured from the velocities before and after.
    pub e: f64,
    /// Contact duration from the interpolated gap crossings, s.
    pub duration: f64,
    /// Velocity and spin after the contact, body 0.
    pub v_after: Vec3,
    pub w_after: Vec3,
}

/// Run a prepared two-body (or body-wall) scene until the contact is over.
/// `gap` returns the surface gap (m) and `vn` the approach speed along the normal.
fn run_collision(dem: &mut Dem, gap: impl Fn(&Dem) -> f64, vn: impl Fn(&Dem) -> f64, t_c: f64) -> Result<Collision, String> {
    let v0 = vn(dem);
    let mut g_prev = gap(dem);
    let mut t_prev = dem.time;
    let (mut t_start, mut t_end) = (None, None);
    let max_steps = ((20.0 * t_c + g_prev / v0.abs().max(1e-9)) / dem.dt) as u64 + 100;
    for _ in 0..max_steps {
        dem.step().map_err(|e| e.to_string())?;
        let g = gap(dem);
        if t_start.is_none() && g_prev > 0.0 && g <= 0.0 {
            t_start = Some(t_prev + dem.dt * g_prev / (g_prev - g));
        }
        if t_start.is_some() && g_prev <= 0.0 && g > 0.0 {
            t_end = Some(t_prev + dem.dt * (-g_prev) / (g - g_prev));
        }
        g_prev = g;
        t_prev = dem.time;
        // Two more steps after separation: the window may still act.
        if t_end.is_some() && g > 0.0 && dem.time > t_end.unwrap() + 2.0 * dem.dt {
            break;
        }
    }
    let (Some(a), Some(b)) = (t_start, t_end) else {
        return Err("the contact did not start and end within the run".into());
    };
    let p = &dem.particles;
    Ok(Collision {
        e: -vn(dem) / v0,
        duration: b - a,
        v_after: p.v[0],
        w_after: p.w[0],
    })
}

fn mass(d: f64, rho: f64) -> f64 {
    rho * PI * d.powi(3) / 6.0
}

/// Two equal particles head-on (or one particle against the floor `z = 0`),
/// restitution `e_n`, step `dt`, starting with surface gap `gap0`.
pub fn binary_collision(
    base: &Case,
    wall: bool,
    e_n: f64,
    dt: f64,
    gap0: f64,
    speed: f64,
    integration: ContactIntegration,
) -> Result<(Collision, f64), String> {
    impact(base, wall, e_n, dt, gap0, [0.0, speed], integration)
}

/// As [`binary_collision`], with a tangential velocity: `v = [v_t, v_n]`
/// (along x and towards the other body / the wall), m/s.
/// The analytic contact time of a setting: the case's (first) particle
/// against its twin, or against a wall, with normal restitution `e_n`, s.
pub fn setting_contact_time(base: &Case, wall: bool, e_n: f64) -> Result<f64, String> {
    let s = base.particles.as_ref().ok_or("the case has no [particles]")?;
    let d = match s.init.first() {
        Some(InitSpec::List { particles, .. }) if !particles.is_empty() => particles[0].d,
        _ => return Err("the case must list its particle(s) under particles.init".into()),
    };
    let spec = if wall {
        s.wall_contact.as_ref().unwrap_or(&s.contact)
    } else {
        &s.contact
    };
    let (k_n, _, e_t, mu) = linear_params(spec)?;
    let m = mass(d, s.materials[0].density);
    use crate::closures::contact::ContactLaw;
    Ok(LinearSpringDashpot::new(k_n, e_n, e_t, mu).contact_time(if wall { m } else { 0.5 * m }, 0.0, 0.0))
}

pub fn impact(
    base: &Case,
    wall: bool,
    e_n: f64,
    dt: f64,
    gap0: f64,
    v: [f64; 2],
    integration: ContactIntegration,
) -> Result<(Collision, f64), String> {
    let speed = v[1];
    let t_c = setting_contact_time(base, wall, e_n)?;
    let mut case = base.clone();
    let s = case.particles.as_mut().ok_or("the case has no [particles]")?;
    let d = match s.init.first() {
        Some(InitSpec::List { particles, .. }) if !particles.is_empty() => particles[0].d,
        _ => return Err("the case must list its particle(s) under particles.init".into()),
    };
    let r = 0.5 * d;
    s.dt = dt;
    s.contact_integration = integration;
    let spec = if wall {
        s.wall_contact.get_or_insert(s.contact)
    } else {
        &mut s.contact
    };
    let (k_n, _, e_t, mu) = linear_params(spec)?;
    *spec = ContactSpec::LinearSpringDashpot { k_n, e_n, e_t, mu };
    let list = if wall {
        vec![ParticleSpec {
            x: [0.0, 0.0, r + gap0],
            v: [v[0], 0.0, -speed],
            w: [0.0; 3],
            d,
        }]
    } else {
        vec![
            ParticleSpec {
                x: [-(r + 0.5 * gap0), 0.0, 0.0],
                v: [0.5 * speed, 0.0, 0.0],
                w: [0.0; 3],
                d,
            },
            ParticleSpec {
                x: [r + 0.5 * gap0, 0.0, 0.0],
                v: [-0.5 * speed, 0.0, 0.0],
                w: [0.0; 3],
                d,
            },
        ]
    };
    s.init = vec![InitSpec::List {
        material: s.materials[0].name.clone(),
        frozen: false,
        particles: list,
    }];
    if wall {
        s.walls = vec![crate::case::WallSpec::Plane {
            point: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
            extent_min: None,
            extent_max: None,
        }];
    } else {
        s.walls.clear();
    }
    s.gravity = [0.0; 3];
    let mut dem = Dem::from_case(s, &case.base_dir, 1).map_err(|e| e.to_string())?;
    let c = if wall {
        run_collision(
            &mut dem,
            |d| d.particles.x[0].z - d.particles.radius[0],
            |d| -d.particles.v[0].z,
            t_c,
        )?
    } else {
        run_collision(
            &mut dem,
            |d| (d.particles.x[1] - d.particles.x[0]).norm() - d.particles.radius[0] - d.particles.radius[1],
            |d| d.particles.v[0].x - d.particles.v[1].x,
            t_c,
        )?
    };
    Ok((c, t_c))
}

fn tag(e: f64, frac: f64) -> String {
    format!("e={e},dt=tc/{}", (1.0 / frac).round())
}

fn collision_check(ctx: &CheckContext, wall: bool) -> Result<CheckOutput, String> {
    let base = load(ctx)?;
    let mut out = CheckOutput::default();
    let mut csv = String::from("e_n,dt_over_tc,phase,e_measured,duration_s,t_c_s\n");
    // (input e, worst measured e) per step, for the chart.
    let mut worst_by_step: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
    for e in [0.5, 0.86, 0.96] {
        for (fi, frac) in [0.1, 0.02].into_iter().enumerate() {
            let mut worst_e: f64 = e;
            let mut worst_t: Option<(f64, f64)> = None;
            let dt = frac * setting_contact_time(&base, wall, e)?;
            for k in 0..PHASES {
                // At least one step of gap (at 1 m/s): a contact already
                // inside the first step's impulse window would lose the part
                // of that window before t = 0 (half its first impulse), a
                // start-up effect, not the scheme's restitution.
                let gap0 = 2e-6 + (1.0 + k as f64 / PHASES as f64) * dt;
                let (c, t_c) = binary_collision(&base, wall, e, dt, gap0, 1.0, ContactIntegration::Windowed)?;
                let _ = writeln!(csv, "{e},{frac},{},{},{},{}", k as f64 / PHASES as f64, c.e, c.duration, t_c);
                if (c.e - e).abs() > (worst_e - e).abs() {
                    worst_e = c.e;
                }
                if worst_t.is_none_or(|(d, tc)| (c.duration - t_c).abs() / t_c > (d - tc).abs() / tc) {
                    worst_t = Some((c.duration, t_c));
                }
            }
            worst_by_step[fi].push((e, worst_e));
            out.measured.push(Measured::against(
                format!("restitution[{}]", tag(e, frac)),
                worst_e,
                e,
                "input e_n (the linear law's exact restitution); worst of 8 start phases",
            ));
            let (d, tc) = worst_t.unwrap();
            out.measured.push(Measured::against(
                format!("contact_time[{}]", tag(e, frac)),
                d,
                tc,
                "analytic t_c = sqrt(m_ab (pi^2 + ln^2 e_n) / k_n); worst of 8 start phases",
            ));
        }
    }
    let path = ctx.out.join("collisions.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    let [coarse, fine] = worst_by_step;
    let plot = Plot::new(
        format!(
            "{}: restitution against input (worst of {PHASES} phases)",
            if wall { "Wall impact" } else { "Head-on" }
        ),
        "input e_n [-]",
        "measured e_n [-]",
    )
    .with(Series::new("dt = t_c/10", coarse, Style::Markers))
    .with(Series::new("dt = t_c/50", fine, Style::Markers))
    .with(Series::new("exact", vec![(0.45, 0.45), (1.0, 1.0)], Style::Dashed));
    let svg = ctx.out.join("restitution.svg");
    plot.write(&svg).map_err(|e| e.to_string())?;
    out.artifacts.push(svg);
    Ok(out)
}

fn head_on(ctx: &CheckContext) -> Result<CheckOutput, String> {
    collision_check(ctx, false)
}

fn wall_normal(ctx: &CheckContext) -> Result<CheckOutput, String> {
    collision_check(ctx, true)
}

/// The model's oblique wall impact integrated independently of the DEM code:
/// closed-form normal motion is not used; both directions are stepped with a
/// tiny step (t_c / 20000) by symplectic Euler, which converges to the exact
/// solution of the model. Returns (v_t, v_n, omega_y) after the contact.
pub fn oblique_reference(law: &LinearSpringDashpot, m: f64, r: f64, vt0: f64, vn0: f64) -> (f64, f64, f64) {
    use crate::closures::contact::ContactLaw;
    let t_c = law.contact_time(m, 0.0, 0.0);
    let h = t_c / 20000.0;
    let inertia = 0.4 * m * r * r;
    let (eta_n, eta_t) = (law.eta_n(m), law.eta_t(m));
    // delta: overlap, positive into the wall; starts at 0 with rate vn0.
    let (mut delta, mut ddot) = (0.0f64, vn0);
    let (mut vx, mut wy, mut st) = (vt0, 0.0f64, 0.0f64);
    let mut t = 0.0;
    loop {
        let f_n = law.k_n * delta + eta_n * ddot; // repulsive magnitude along +z
        let vc = vx - r * wy; // contact-point slip velocity along x
        st += vc * h;
        let trial = -law.k_t * st - eta_t * vc;
        let limit = law.mu * f_n.abs();
        let f_t = if trial.abs() > limit {
            let f = limit * trial.signum();
            st = -f / law.k_t;
            f
        } else {
            trial
        };
        ddot -= f_n / m * h;
        delta += ddot * h;
        vx += f_t / m * h;
        wy += -r * f_t / inertia * h;
        t += h;
        if delta <= 0.0 && t > 0.1 * t_c {
            break;
        }
    }
    (vx, -ddot, wy)
}

/// Gross sliding throughout (closed form): the friction impulse is
/// `mu * m * J`, with `J = integral |d^2 delta/dt^2| dt` of the damped
/// oscillator, `J = vn0 (1 - e) - 2 min(d delta/dt)`. Returns (v_t, omega_y)
/// and whether gross sliding holds (`v_t0 > 3.5 mu J`).
pub fn gross_sliding(law: &LinearSpringDashpot, m: f64, r: f64, vt0: f64, vn0: f64, e: f64) -> (f64, f64, bool) {
    let eta = law.eta_n(m);
    let a = eta / (2.0 * m);
    let wd = (law.k_n / m - a * a).sqrt();
    let rate = |t: f64| vn0 * (-a * t).exp() * ((wd * t).cos() - a / wd * (wd * t).sin());
    // Minimum of the overlap rate on (0, t_c]: golden-section search.
    let (mut lo, mut hi) = (0.0, PI / wd);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let c = hi - g * (hi - lo);
        let d = lo + g * (hi - lo);
        if rate(c) < rate(d) {
            hi = d;
        } else {
            lo = c;
        }
    }
    let min_rate = rate(0.5 * (lo + hi)).min(-e * vn0);
    let j = vn0 * (1.0 - e) - 2.0 * min_rate;
    let dv = law.mu * j;
    (vt0 - dv, 2.5 * dv / r, vt0 > 3.5 * dv)
}

fn oblique(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let base = load(ctx)?;
    let s = base.particles.as_ref().ok_or("no [particles]")?;
    let (k_n, e, e_t, mu) = linear_params(s.wall_contact.as_ref().unwrap_or(&s.contact))?;
    let d = match s.init.first() {
        Some(InitSpec::List { particles, .. }) if !particles.is_empty() => particles[0].d,
        _ => return Err("the case must list its particle under particles.init".into()),
    };
    let r = 0.5 * d;
    let m = mass(d, s.materials[0].density);
    let law = LinearSpringDashpot::new(k_n, e, e_t, mu);
    use crate::closures::contact::ContactLaw;
    let t_c = law.contact_time(m, 0.0, 0.0);
    let speed = 1.0;
    // The stick-slip switch makes the tangential rebound first order in dt:
    // the comparison runs at t_c/200 and the order is measured from t_c/50,
    // t_c/100 and t_c/200 at 5 degrees, where sticking and slipping alternate.
    let steps_per_tc = 200.0;
    let mut out = CheckOutput::default();
    let mut csv = String::from(
        "theta_deg,vt_before,vn_before,vt_after,vn_after,omega_after,vt_ref,vn_ref,omega_ref,vt_sliding,omega_sliding,gross_sliding\n",
    );
    let (mut err_vt, mut err_w, mut err_vn, mut err_slide): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    let mut curves: [Vec<(f64, f64)>; 4] = Default::default();
    for theta_deg in (5..=85).step_by(5) {
        let th = (theta_deg as f64).to_radians();
        let (vt0, vn0) = (speed * th.sin(), speed * th.cos());
        let (c, _) = impact(&base, true, e, t_c / steps_per_tc, 3e-6, [vt0, vn0], ContactIntegration::Windowed)?;
        let (vt_ref, vn_ref, w_ref) = oblique_reference(&law, m, r, vt0, vn0);
        let (vt_sl, w_sl, sliding) = gross_sliding(&law, m, r, vt0, vn0, e);
        let (vt1, vn1, w1) = (c.v_after.x, c.v_after.z, c.w_after.y);
        err_vt = err_vt.max((vt1 - vt_ref).abs() / speed);
        err_vn = err_vn.max((vn1 - vn_ref).abs() / speed);
        err_w = err_w.max((w1 - w_ref).abs() * r / speed);
        if sliding {
            err_slide = err_slide.max((vt1 - vt_sl).abs() / speed).max((w1 - w_sl).abs() * r / speed);
        }
        let _ = writeln!(
            csv,
            "{theta_deg},{vt0},{},{vt1},{vn1},{w1},{vt_ref},{vn_ref},{w_ref},{vt_sl},{w_sl},{sliding}",
            -vn0
        );
        let th = theta_deg as f64;
        curves[0].push((th, vt1 / vt0));
        curves[1].push((th, vt_ref / vt0));
        curves[2].push((th, w1 * r / vt0));
        curves[3].push((th, w_ref * r / vt0));
    }
    let path = ctx.out.join("oblique.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    let [a, b, c, d] = curves;
    let plot = Plot::new(
        "Oblique wall impact: rebound against impact angle (1 m/s, dt = t_c/200)",
        "impact angle from the normal [deg]",
        "rebound / incoming tangential speed",
    )
    .with(Series::new("v_t' / v_t (cfddem)", a, Style::Markers))
    .with(Series::new("v_t' / v_t (exact)", b, Style::Dashed))
    .with(Series::new("R w' / v_t (cfddem)", c, Style::Markers))
    .with(Series::new("R w' / v_t (exact)", d, Style::Dashed));
    let svg = ctx.out.join("oblique_rebound.svg");
    plot.write(&svg).map_err(|e| e.to_string())?;
    out.artifacts.push(svg);
    let src = "converged solution of the same model (symplectic Euler, t_c/20000)";
    out.measured.push(Measured::against("max_error_vt_over_v0", err_vt, 0.0, src));
    out.measured.push(Measured::against("max_error_vn_over_v0", err_vn, 0.0, src));
    out.measured.push(Measured::against("max_error_omegaR_over_v0", err_w, 0.0, src));
    out.measured.push(Measured::against(
        "max_error_vs_gross_sliding_over_v0",
        err_slide,
        0.0,
        "closed-form gross-sliding rebound (angles where it holds)",
    ));
    let th: f64 = 5f64.to_radians();
    let (vt0, vn0) = (speed * th.sin(), speed * th.cos());
    let (_, _, w_ref) = oblique_reference(&law, m, r, vt0, vn0);
    let mut errs = Vec::new();
    for n in [50.0, 100.0, 200.0] {
        let (c, _) = impact(&base, true, e, t_c / n, 3e-6, [vt0, vn0], ContactIntegration::Windowed)?;
        errs.push((c.w_after.y - w_ref).abs());
    }
    out.measured.push(Measured::against(
        "spin_error_order_5deg",
        (errs[0] / errs[2]).log2() / 2.0,
        1.0,
        "first order expected from the stick-slip switch",
    ));
    Ok(out)
}

fn bounce(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let base = load(ctx)?;
    let s = base.particles.as_ref().ok_or("no [particles]")?;
    let (_, e, _, _) = linear_params(s.wall_contact.as_ref().unwrap_or(&s.contact))?;
    let (h0, d) = match s.init.first() {
        Some(InitSpec::List { particles, .. }) if !particles.is_empty() => (particles[0].x[2], particles[0].d),
        _ => return Err("the case must list its particle under particles.init".into()),
    };
    let r = 0.5 * d;
    let g = -s.gravity[2];
    let m = mass(d, s.materials[0].density);
    let mut dem = Dem::from_case(s, &base.base_dir, 1).map_err(|e| e.to_string())?;
    let mut out = CheckOutput::default();
    let mut peaks = Vec::new();
    let mut in_flight_energy: Vec<f64> = Vec::new();
    let energy = |d: &Dem| m * g * d.particles.x[0].z + 0.5 * m * d.particles.v[0].norm_squared();
    let mut was_contact = false;
    let mut first_flight = true;
    let mut recorded = true;
    let max_steps = (10.0 * (2.0 * h0 / g).sqrt() / dem.dt) as u64;
    let mut csv = String::from("t,z,vz\n");
    for step in 0..max_steps {
        dem.step().map_err(|e| e.to_string())?;
        let z = dem.particles.x[0].z;
        let vz = dem.particles.v[0].z;
        if step % 50 == 0 {
            let _ = writeln!(csv, "{},{z},{vz}", dem.time);
        }
        let contact = dem.last.wall.contacts > 0;
        if contact {
            first_flight = false;
            recorded = false;
        } else if first_flight {
            in_flight_energy.push(energy(&dem));
        } else if !recorded && !was_contact && vz > 0.0 {
            // Ballistic flight: the apex follows exactly from the current state.
            peaks.push(z + vz * vz / (2.0 * g));
            recorded = true;
            if peaks.len() == 5 {
                break;
            }
        }
        was_contact = contact;
    }
    let path = ctx.out.join("bounce.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    if peaks.len() < 5 {
        return Err(format!("only {} bounces seen", peaks.len()));
    }
    let exact = |k: usize| (h0 - r) * e.powi(2 * k as i32) + r;
    let plot = Plot::new("Bouncing sphere: peak heights", "bounce", "peak height of the centre [m]")
        .with(Series::new(
            "cfddem",
            peaks.iter().enumerate().map(|(k, h)| ((k + 1) as f64, *h)).collect(),
            Style::Markers,
        ))
        .with(Series::new(
            "(h0 - R) e^2k + R",
            (0..=5).map(|k| (k as f64, exact(k))).collect(),
            Style::Dashed,
        ));
    let svg = ctx.out.join("bounce_heights.svg");
    plot.write(&svg).map_err(|e| e.to_string())?;
    out.artifacts.push(svg);
    for (k, h) in peaks.iter().enumerate() {
        let expect = exact(k + 1);
        out.measured.push(Measured::against(
            format!("peak_height_{}", k + 1),
            *h,
            expect,
            "h_k = (h_0 - R) e^(2k) + R",
        ));
    }
    let e0 = in_flight_energy[0];
    let drift = in_flight_energy.iter().map(|x| (x - e0).abs()).fold(0.0, f64::max) / e0;
    out.measured.push(Measured::against(
        "free_flight_energy_drift",
        drift,
        0.0,
        "exact conservation in ballistic flight",
    ));
    // Observed order of the restitution error of a single bounce-free impact,
    // of the windowed scheme itself: without the step calibration of the
    // damping (`dem::calibration`), which removes the mean error at each
    // step and leaves the phase spread, converging faster.
    let mut scheme = base.clone();
    if let Some(s) = scheme.particles.as_mut() {
        s.calibrate_damping = Some(false);
    }
    let mut errs = Vec::new();
    for frac in [0.1, 0.05, 0.025] {
        let mut worst: f64 = 0.0;
        let dt = frac * setting_contact_time(&base, true, e)?;
        for k in 0..PHASES {
            let (c, _) = binary_collision(
                &scheme,
                true,
                e,
                dt,
                2e-6 + (1.0 + k as f64 / PHASES as f64) * dt,
                1.0,
                ContactIntegration::Windowed,
            )?;
            worst = worst.max((c.e - e).abs());
        }
        errs.push(worst);
    }
    let order = (errs[0] / errs[2]).log2() / 2.0;
    out.measured.push(Measured::against(
        "restitution_error_order",
        order,
        2.0,
        "second-order integration (windowed contacts)",
    ));
    Ok(out)
}

/// Bed statistics of a settled packing: (solid fraction in the middle half
/// of the bed, bed height = 99th percentile of centre heights + R).
pub fn bed_stats(dem: &Dem, area: f64) -> (f64, f64) {
    let p = &dem.particles;
    let mut z: Vec<f64> = p.x.iter().map(|x| x.z).collect();
    z.sort_by(|a, b| a.total_cmp(b));
    let r = p.max_radius();
    let h = z[((0.99 * (z.len() - 1) as f64).round()) as usize] + r;
    let (lo, hi) = (0.25 * h, 0.75 * h);
    let vol: f64 = (0..p.len())
        .filter(|&i| p.x[i].z >= lo && p.x[i].z < hi)
        .map(|i| 4.0 / 3.0 * PI * p.radius[i].powi(3))
        .sum();
    (vol / (area * (hi - lo)), h)
}

fn run_dem(case: &Case) -> Result<Dem, String> {
    let s = case.particles.as_ref().ok_or("no [particles]")?;
    let mut dem = Dem::from_case(s, &case.base_dir, case.simulation.seed).map_err(|e| e.to_string())?;
    let n = (case.simulation.duration / dem.dt).round() as u64;
    for _ in 0..n {
        dem.step().map_err(|e| e.to_string())?;
    }
    Ok(dem)
}

fn packing(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let case = load(ctx)?;
    let dem = run_dem(&case)?;
    let s = case.particles.as_ref().unwrap();
    let (lo, hi) = match s.walls.first() {
        Some(crate::case::WallSpec::Box { min, max }) => (*min, *max),
        _ => return Err("the packing case needs a box wall first".into()),
    };
    let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let (phi, h) = bed_stats(&dem, area);
    let ke = dem.particles.kinetic_energy();
    let mut out = CheckOutput::default();
    out.measured.push(Measured::value("solid_fraction", phi));
    out.measured.push(Measured::value("bed_height", h));
    out.measured.push(Measured::value("kinetic_energy", ke));
    let path = ctx.out.join("packing_final.csv");
    crate::output::write_atomic(&path, crate::dem::init::write_csv(&dem.particles).as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    Ok(out)
}

/// The 20,000-particle pour against LIGGGHTS's statistics.
fn packing_liggghts(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let case = load(ctx)?;
    let refpath = ctx.dir.join("../../../reference/liggghts/packing/packing_stats.json");
    let text =
        std::fs::read_to_string(&refpath).map_err(|e| format!("{}: {e} (rerun reference/liggghts/run.sh packing)", refpath.display()))?;
    let r: serde_json::Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    let get = |k: &str| r[k].as_f64().ok_or(format!("{k} missing in {}", refpath.display()));
    let t0 = std::time::Instant::now();
    let dem = run_dem(&case)?;
    let wall = t0.elapsed().as_secs_f64();
    let (phi, h) = bed_stats(&dem, 0.07 * 0.006);
    let mut out = CheckOutput::default();
    out.measured
        .push(Measured::against("solid_fraction", phi, get("solid_fraction")?, "LIGGGHTS 3.8"));
    out.measured
        .push(Measured::against("bed_height", h, get("bed_height_H")?, "LIGGGHTS 3.8"));
    out.measured.push(Measured::value("kinetic_energy", dem.particles.kinetic_energy()));
    let summary = serde_json::json!({
        "cfddem_wall_seconds": wall,
        "steps": dem.steps,
        "particles": dem.particles.len(),
        "liggghts_wall_seconds": get("liggghts_wall_time_s")?,
        "liggghts_steps": get("steps")?,
    });
    let path = ctx.out.join("packing_timing.json");
    crate::output::write_json(&path, &summary).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    Ok(out)
}

/// Largest difference of positions and velocities between two runs, by id.
fn max_state_difference(a: &Dem, b: &Dem) -> f64 {
    let (pa, pb) = (&a.particles, &b.particles);
    if pa.len() != pb.len() {
        return f64::INFINITY;
    }
    let mut ia: Vec<usize> = (0..pa.len()).collect();
    let mut ib = ia.clone();
    ia.sort_by_key(|&i| pa.id[i]);
    ib.sort_by_key(|&i| pb.id[i]);
    let mut m: f64 = 0.0;
    for (&i, &j) in ia.iter().zip(&ib) {
        if pa.id[i] != pb.id[j] {
            return f64::INFINITY;
        }
        m = m
            .max((pa.x[i] - pb.x[j]).amax())
            .max((pa.v[i] - pb.v[j]).amax())
            .max((pa.w[i] - pb.w[j]).amax());
    }
    m
}

fn invariance(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let case = load(ctx)?;
    let in_pool = |threads: usize, case: &Case| -> Result<Dem, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        pool.install(|| run_dem(case))
    };
    let one = in_pool(1, &case)?;
    let two = in_pool(2, &case)?;
    let mut resorted = case.clone();
    {
        let s = resorted.particles.as_mut().unwrap();
        s.sort_interval = 37;
        s.skin *= 1.7;
    }
    let other = in_pool(2, &resorted)?;
    let mut out = CheckOutput::default();
    out.measured.push(Measured::against(
        "max_difference_1_vs_2_threads",
        max_state_difference(&one, &two),
        0.0,
        "bit-identical by construction",
    ));
    out.measured.push(Measured::against(
        "max_difference_resort_and_skin",
        max_state_difference(&two, &other),
        0.0,
        "bit-identical by construction (sums in partner-id order)",
    ));
    Ok(out)
}

/// Read a reference CSV into rows of named numbers.
fn read_reference(path: &std::path::Path) -> Result<Vec<std::collections::HashMap<String, f64>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e} (rerun reference/liggghts/run.sh)", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty reference file")?.split(',').collect();
    Ok(lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter_map(|(h, v)| v.trim().parse::<f64>().ok().map(|x| (h.to_string(), x)))
                .collect()
        })
        .collect())
}

/// Collisions of `reference/liggghts/{head_on,wall_normal,oblique}` rerun
/// with the `classic` contact integration (LIGGGHTS's scheme), same initial
/// gap, velocities and dt: post-collision velocities compared.
fn liggghts_collisions(ctx: &CheckContext) -> Result<CheckOutput, String> {
    let base = load(ctx)?;
    let refdir = ctx.dir.join("../../../reference/liggghts");
    let mut out = CheckOutput::default();
    let mut csv = String::from("case,e_n,dt,gap0,theta_deg,liggghts_v,cfddem_classic_v,cfddem_windowed_v\n");
    for (name, wall) in [("head_on", false), ("wall_normal", true)] {
        let rows = read_reference(&refdir.join(name).join(format!("{name}.csv")))?;
        let mut worst: f64 = 0.0;
        let mut worst_w: f64 = 0.0;
        for r in &rows {
            let (e, dt, gap0) = (r["e_n"], r["dt"], r["gap0"]);
            let (lig, v0) = if wall {
                (r["vz_after"], -r["vz_before"])
            } else {
                (r["v1x_after"], r["v1x_before"] - r["v2x_before"])
            };
            let (c, _) = binary_collision(&base, wall, e, dt, gap0, v0, ContactIntegration::Classic)?;
            let (cw, _) = binary_collision(&base, wall, e, dt, gap0, v0, ContactIntegration::Windowed)?;
            let mine = if wall { c.v_after.z } else { c.v_after.x };
            let mine_w = if wall { cw.v_after.z } else { cw.v_after.x };
            worst = worst.max((mine - lig).abs() / lig.abs());
            worst_w = worst_w.max((mine_w - lig).abs() / lig.abs());
            let _ = writeln!(csv, "{name},{e},{dt},{gap0},0,{lig},{mine},{mine_w}");
        }
        out.measured.push(Measured::against(
            format!("{name}_max_rel_difference_classic"),
            worst,
            0.0,
            "LIGGGHTS 3.8 run (reference/liggghts)",
        ));
        let _ = worst_w; // in the CSV: the windowed scheme differs by LIGGGHTS's phase error
    }
    let rows = read_reference(&refdir.join("oblique/oblique.csv"))?;
    let s = base.particles.as_ref().ok_or("no [particles]")?;
    let (k_n, e, e_t, mu) = linear_params(s.wall_contact.as_ref().unwrap_or(&s.contact))?;
    let law = LinearSpringDashpot::new(k_n, e, e_t, mu);
    let d = match s.init.first() {
        Some(InitSpec::List { particles, .. }) if !particles.is_empty() => particles[0].d,
        _ => return Err("the case must list its particle(s) under particles.init".into()),
    };
    let m = mass(d, s.materials[0].density);
    use crate::closures::contact::ContactLaw;
    let t_c = law.contact_time(m, 0.0, 0.0);
    let (mut wn, mut wt, mut ww): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for r in &rows {
        let (vt0, vn0) = (r["vt_before"], -r["vn_before"]);
        let speed = vt0.hypot(vn0);
        let (c, _) = impact(&base, true, e, t_c / 50.0, 0.5e-5, [vt0, vn0], ContactIntegration::Classic)?;
        wn = wn.max((c.v_after.z - r["vn_after"]).abs() / speed);
        wt = wt.max((c.v_after.x - r["vt_after"]).abs() / speed);
        ww = ww.max((c.w_after.y - r["omega_after"]).abs() * 0.5 * d / speed);
        let _ = writeln!(
            csv,
            "oblique,{e},{},{},{},{},{},",
            t_c / 50.0,
            0.5e-5,
            r["theta_deg"],
            r["vt_after"],
            c.v_after.x
        );
    }
    let src = "LIGGGHTS 3.8 run (reference/liggghts/oblique)";
    out.measured
        .push(Measured::against("oblique_max_difference_vn_over_v0", wn, 0.0, src));
    out.measured
        .push(Measured::against("oblique_max_difference_vt_over_v0", wt, 0.0, src));
    out.measured
        .push(Measured::against("oblique_max_difference_omegaR_over_v0", ww, 0.0, src));
    let path = ctx.out.join("liggghts_collisions.csv");
    crate::output::write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    out.artifacts.push(path);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dem::calibration` replays the windowed kernel for one contact: its
    /// restitution must be the DEM's (head-on and at a wall, continuous
    /// damping, several start phases) to round-off.
    #[test]
    fn calibration_replica_matches_the_dem() {
        use crate::closures::contact::{damping_factor, ContactLaw};
        use crate::dem::calibration::discrete_restitution;
        let mut base = Case::from_file(std::path::Path::new("verification/dem/head_on/case.toml")).unwrap();
        base.particles.as_mut().unwrap().calibrate_damping = Some(false);
        let s = base.particles.as_ref().unwrap();
        let (k_n, _, _, _) = linear_params(&s.contact).unwrap();
        let d = match s.init.first() {
            Some(InitSpec::List { particles, .. }) => particles[0].d,
            _ => unreachable!(),
        };
        let m = mass(d, s.materials[0].density);
        for (wall, m_eff) in [(false, 0.5 * m), (true, m)] {
            for e in [0.5, 0.86] {
                let t_c = LinearSpringDashpot::new(k_n, e, 1.0, 0.0).contact_time(m_eff, 0.0, 0.0);
                let dt = t_c / 10.0;
                for phase in [0.1, 0.45, 0.8] {
                    let (c, _) = binary_collision(&base, wall, e, dt, (1.0 + phase) * dt, 1.0, ContactIntegration::Windowed).unwrap();
                    let replica = discrete_restitution(damping_factor(e), k_n * dt * dt / m_eff, phase);
                    assert!(
                        (c.e - replica).abs() < 1e-9,
                        "wall {wall} e {e} phase {phase}: DEM {} replica {replica}",
                        c.e
                    );
                }
            }
        }
    }

    /// The DEM oblique impact converges to the reference as dt shrinks.
    #[test]
    fn oblique_converges_to_reference() {
        let law = LinearSpringDashpot::new(1600.0, 0.86, 0.33, 0.15);
        let d = 0.85e-3;
        let m = mass(d, 2500.0);
        let r = 0.5 * d;
        use crate::closures::contact::ContactLaw;
        let t_c = law.contact_time(m, 0.0, 0.0);
        let th: f64 = 5f64.to_radians();
        let (vt0, vn0) = (th.sin(), th.cos());
        let (vt_ref, _, w_ref) = oblique_reference(&law, m, r, vt0, vn0);
        let text = format!(
            "[simulation]\nduration = 1e-3\n[particles]\ndt = 1e-6\ncontact = {{ model = \"linear_spring_dashpot\", k_n = 1600.0, e_n = 0.86, e_t = 0.33, mu = 0.15 }}\n[[particles.walls]]\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n[[particles.init]]\nkind = \"list\"\nparticles = [ {{ x = [0.0, 0.0, {}], v = [{vt0}, 0.0, {}], d = {d} }} ]\n",
            r + 3e-6,
            -vn0
        );
        let mut errs = Vec::new();
        for n in [50.0, 200.0, 800.0] {
            let mut case = Case::from_toml(&text, std::path::Path::new(".")).unwrap();
            case.particles.as_mut().unwrap().dt = t_c / n;
            let mut dem = Dem::from_case(case.particles.as_ref().unwrap(), std::path::Path::new("."), 1).unwrap();
            let c = run_collision(
                &mut dem,
                |d| d.particles.x[0].z - d.particles.radius[0],
                |d| -d.particles.v[0].z,
                t_c,
            )
            .unwrap();
            errs.push(((c.v_after.x - vt_ref).abs(), (c.w_after.y - w_ref).abs() * r));
        }
        eprintln!("{errs:?}");
        assert!(errs[2].0 < 0.2 * errs[0].0 && errs[2].1 < 0.2 * errs[0].1, "{errs:?}");
    }
}
