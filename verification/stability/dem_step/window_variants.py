#!/usr/bin/env python3
"""Why the old windowed scheme failed early on the oscillating lattice, and what a
conservative window costs: a 1-D model of both (issue 7).

    python3 verification/stability/dem_step/window_variants.py        # about 1 s

Two 1-D replicas of cfddem's windowed contact pass (kick, drift, window at
the predicted velocity, kick; `src/dem/contacts.rs`):

1. A chain of 8 undamped beads (1 mm, 2500 kg/m3, k_n = 1000 N/m) between
   two walls, pre-compressed by 1 % of a diameter, the walls overlapped by a
   quarter of that (stability/dem_step's oscillating lattice along one axis),
   1 mm/s random velocities: the largest stable dt / t_c by bisection, with
   the same criterion as the Rust check (kinetic energy above 100 times its
   largest value in the first 200 of 3000 steps).
2. A lone linear contact (k_n = 1600 N/m) at 64 start phases: the
   restitution's mean error and its spread about the mean (what the step
   calibration of the damping cannot remove), at dt = t_c/10.

Window variants:
- `none`: no window (the classic contact test, psi > 0).
- `window`: cfddem's until 2026-12-21: the half-width |u| dt / 2 from
  this step's rate.
- `frozen_exit`: as `window`, but a stay in the partial band (|psi| < s)
  that began from full contact keeps the half-width of its first step, so
  that the force of the stay is a function of the overlap alone; the
  dashpot's window fraction comes from the same frozen half-width.
- `frozen_spring`: the spring as in `frozen_exit`, the dashpot's window
  fraction from this step's rate as in `window`. The dashpot always takes
  energy out, whatever its fraction, so only the spring needs to be
  conservative; the dashpot's fraction is what sets the exit's accuracy.
  cfddem's window since 2026-12-21 (`window` in src/dem/contacts.rs).
"""
import math
import random


def window_force(psi, u, dt, k, state, variant):
    """Force magnitude (repulsive) and new state for overlap psi, rate u.
    state = (frozen half-width or 0, previous zone: 0 out, 1 band, 2 full)."""
    frozen, was = state
    if variant == "none":
        return (k * psi if psi > 0 else 0.0), (0.0, 0)
    s = frozen if frozen > 0 else 0.5 * abs(u) * dt
    if psi + s <= 0:
        return 0.0, (0.0, 0)
    if psi - s >= 0:
        return k * psi, (0.0, 2)
    keep = s if (variant in ("frozen_exit", "frozen_spring") and (was == 2 or frozen > 0)) else 0.0
    return k * (psi + s) ** 2 / (4 * s), (keep, 1)


def chain_stable(f, variant, n=8, d=1e-3, rho=2500.0, k=1000.0, wall=0.25):
    m = rho * math.pi / 6 * d**3
    t_c = math.pi * math.sqrt(0.5 * m / k)
    dt, h = f * t_c, 0.5 * f * t_c
    sp = 0.99 * d
    first = 0.5 * d - wall * (d - sp)
    length = 2 * first + (n - 1) * sp
    x = [first + i * sp for i in range(n)]
    rng = random.Random(11)
    v = [rng.uniform(-1e-3, 1e-3) for _ in range(n)]
    states = [(0.0, 0)] * (n + 1)

    def forces(x, vp):
        out = [0.0] * n
        # Contact c: wall-0, (0,1), ..., (n-2,n-1), (n-1)-wall.
        for c in range(n + 1):
            a, b = c - 1, c
            if c == 0:
                psi, u = 0.5 * d - x[0], -vp[0]
            elif c == n:
                psi, u = x[n - 1] + 0.5 * d - length, vp[n - 1]
            else:
                psi, u = d - (x[b] - x[a]), vp[a] - vp[b]
            fc, states[c] = window_force(psi, u, dt, k, states[c], variant)
            if c > 0:
                out[a] -= fc
            if c < n:
                out[b] += fc
        return out

    force = forces(x, v)
    ref = 0.0
    for step in range(3000):
        vh = [v[i] + h * force[i] / m for i in range(n)]
        x = [x[i] + dt * vh[i] for i in range(n)]
        force = forces(x, [vh[i] + h * force[i] / m for i in range(n)])
        v = [vh[i] + h * force[i] / m for i in range(n)]
        ke = sum(0.5 * m * w * w for w in v)
        if not math.isfinite(ke):
            return False
        if step < 200:
            ref = max(ref, ke)
        elif ke > 100 * ref:
            return False
    return True


def chain_limit(variant, lo=0.1, hi=0.7):
    while hi - lo > 0.005 * lo:
        mid = 0.5 * (lo + hi)
        if chain_stable(mid, variant):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def restitution(e, dt_over_tc, phase, variant, k=1600.0, m=1e-6):
    ln = math.log(e)
    zeta = -ln / math.sqrt(math.pi**2 + ln * ln)
    eta = 2 * zeta * math.sqrt(k * m)
    dt = dt_over_tc * math.pi / (math.sqrt(k / m) * math.sqrt(1 - zeta * zeta))
    h = 0.5 * dt
    psi, v, f, touched, state = -dt * (1 + phase), 1.0, 0.0, False, (0.0, 0)
    while True:
        vh = v + h * f / m
        psi += dt * vh
        u = vh + h * f / m
        frozen = state[0] > 0 and variant == "frozen_exit"
        s = state[0] if frozen else 0.5 * abs(u) * dt
        fs, state = window_force(psi, u, dt, k, state, variant)
        # The dashpot's window fraction: from the half-width of this step's
        # rate (from the frozen one in `frozen_exit`).
        if psi + s <= 0:
            frac = 0.0
        elif psi - s >= 0:
            frac = 1.0
        else:
            frac = (psi + s) / (2 * s)
        f = -fs - frac * eta * u if fs > 0 else 0.0
        v = vh + h * f / m
        touched |= f != 0.0
        if touched and f == 0.0 and psi < 0:
            return v


if __name__ == "__main__":
    print("chain of 8, walls overlapped by a quarter: stable dt / t_c")
    for variant in ["none", "window", "frozen_exit", "frozen_spring"]:
        print(f"  {variant:12s} {chain_limit(variant):.3f}")
    print("lone contact at t_c/10, 64 phases: mean error, spread about the mean")
    for variant in ["window", "frozen_exit", "frozen_spring"]:
        for e in [0.5, 0.86, 0.96]:
            errs = [(-restitution(e, 0.1, p / 64, variant) - e) / e for p in range(64)]
            mean = sum(errs) / len(errs)
            spread = max(abs(x - mean) for x in errs)
            print(f"  {variant:12s} e_n {e}: mean {100 * mean:+.3f} %, spread {100 * spread:.3f} %")
