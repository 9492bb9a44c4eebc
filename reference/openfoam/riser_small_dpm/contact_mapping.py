"""Map cfddem's linear spring-dashpot (k_n, e_n) onto OpenFOAM v1912's
pairSpringSliderDashpot / wallSpringSliderDashpot with b = 1.

OpenFOAM v1912 (PairSpringSliderDashpot.C, WallSpringSliderDashpot.C):
  pair:  kN = 4/3 sqrt(R) E*,  R = d_A d_B / (2 (d_A + d_B)) (= d/4),
         E* = E / (2 (1 - nu^2))                  (equal materials)
  wall:  kN = 4/3 sqrt(r) E*_w, r = d/2,
         1/E*_w = (1 - nu^2)/E + (1 - nu_w^2)/E_w
  both:  F_n = kN delta^b - eta_N v_n,  eta_N = alpha sqrt(M kN) delta^(1/4)
         (M = m/2 for a pair of equal particles, m against a wall).
With b = 1 the spring is linear; the dashpot keeps the delta^(1/4) factor,
so the restitution depends on the impact speed. alpha is chosen so that the
restitution equals e_n at V_REF (integrated here with RK4, no attraction
clipping, as in OpenFOAM), and e(v) is tabulated.

Writes JSON on stdout (python3 standard library only).
"""
import json
import math
import sys

D = 0.00085          # m
RHO_P = 2500.0       # kg/m3
K_N = 1600.0         # N/m, cfddem contact.k_n and wall_contact.k_n
E_PP = 0.96
E_PW = 0.86
NU = 0.35            # particle Poisson ratio (enters only the tangential spring)
NU_W = 0.35          # wall Poisson ratio
V_REF = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5   # m/s
DEM_DT = 5e-6
GAS_DT = 5e-5


def restitution(alpha, m, k, v0, nstep=4000):
    """Normal restitution of m x'' + alpha sqrt(m k) x^(1/4) x' + k x = 0,
    x(0) = 0, x'(0) = v0, until x returns to 0 (attraction not clipped)."""
    w = math.sqrt(k / m)
    h = math.pi / w / nstep
    c = alpha * math.sqrt(m * k) / m

    def acc(x, v):
        return -c * max(x, 0.0) ** 0.25 * v - k / m * x

    x, v, t = 0.0, v0, 0.0
    while True:
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        vn = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        t += h
        if xn <= 0.0 and t > h:
            # linear interpolation of the exit velocity
            f = x / (x - xn)
            return -(v + f * (vn - v)) / v0, t - h * (1 - f)
        x, v = xn, vn


def solve_alpha(e, m, k, v0):
    lo, hi = 0.0, 50.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if restitution(mid, m, k, v0, 1000)[0] > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


m = RHO_P * math.pi / 6 * D ** 3
r_pair = D / 4
r_wall = D / 2
estar = K_N * 3 / (4 * math.sqrt(r_pair))
young = 2 * (1 - NU ** 2) * estar
estar_w = K_N * 3 / (4 * math.sqrt(r_wall))
inv_w = 1 / estar_w - (1 - NU ** 2) / young
young_w = (1 - NU_W ** 2) / inv_w
alpha = solve_alpha(E_PP, m / 2, K_N, V_REF)
alpha_w = solve_alpha(E_PW, m, K_N, V_REF)
tab = []
for v in (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0):
    tab.append({"v": v,
                "e_pair": restitution(alpha, m / 2, K_N, v)[0],
                "e_wall": restitution(alpha_w, m, K_N, v)[0],
                "t_c_pair": restitution(alpha, m / 2, K_N, v)[1],
                "t_c_wall": restitution(alpha_w, m, K_N, v)[1]})
t_lin = math.pi / math.sqrt(K_N / (m / 2))
print(json.dumps({
    "particle_mass_kg": m,
    "k_n": K_N, "e_pp": E_PP, "e_pw": E_PW, "v_ref": V_REF,
    "b": 1.0,
    "poissonsRatio": NU, "youngsModulus": young,
    "wall_poissonsRatio": NU_W, "wall_youngsModulus": young_w,
    "kN_pair_check": 4 / 3 * math.sqrt(r_pair) * young / (2 * (1 - NU ** 2)),
    "kN_wall_check": 4 / 3 * math.sqrt(r_wall) / ((1 - NU ** 2) / young + (1 - NU_W ** 2) / young_w),
    "alpha_pair": alpha, "alpha_wall": alpha_w,
    "linear_contact_time_pair_s": t_lin,
    "dem_dt_over_t_c": DEM_DT / t_lin,
    "restitution_vs_speed": tab,
}, indent=1))
