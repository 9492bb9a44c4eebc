#!/usr/bin/env python3
"""Contact parameters of MODEL.md section 6, written out for LIGGGHTS and LAMMPS.

Python standard library only. Run directly to print a table.
"""
import math

R = 4.25e-4            # particle radius, m (d = 0.85 mm)
D = 2.0 * R
RHO = 2500.0           # kg/m3
KN = 1600.0            # N/m
E_T = 0.33             # tangential restitution (sticking regime)
MU = 0.15              # Coulomb friction coefficient
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3
VOL = 4.0 / 3.0 * math.pi * R ** 3

E_PP = 0.96            # riser values
E_PW = 0.86


def lin(e):
    return math.pi ** 2 + math.log(e) ** 2


def contact(e_n, m_ab, e_t=E_T, kn=KN):
    """Return dict with k_n, k_t, eta_n, eta_t, t_c and the per-unit-mass
    damping values gamman = eta_n/m_ab, gammat = eta_t/m_ab."""
    eta_n = -2.0 * math.log(e_n) * math.sqrt(m_ab * kn) / math.sqrt(lin(e_n))
    k_t = (2.0 / 7.0) * kn * lin(e_t) / lin(e_n)
    eta_t = -2.0 * math.log(e_t) * math.sqrt((2.0 / 7.0) * m_ab * k_t) / math.sqrt(lin(e_t))
    t_c = math.sqrt(m_ab * lin(e_n) / kn)
    return dict(e_n=e_n, m_ab=m_ab, kn=kn, kt=k_t, eta_n=eta_n, eta_t=eta_t,
                gamman=eta_n / m_ab, gammat=eta_t / m_ab, t_c=t_c)


def pp(e_n):
    return contact(e_n, MASS / 2.0)


def pw(e_n):
    return contact(e_n, MASS)


def g(x):
    return "%.17g" % x


def liggghts_props(e_pp, e_pw, mu=MU):
    """LIGGGHTS 'fix property/global' lines for 2 atom types:
    type 1 = particles, type 2 = walls (used by fix wall/gran ... type 2).
    The 2-2 entry is never used; it repeats the wall values."""
    a, b = pp(e_pp), pw(e_pw)
    def mat(key):
        return " ".join(g(v) for v in (a[key], b[key], b[key], b[key]))
    lines = [
        "fix m_kn all property/global kn peratomtypepair 2 " + mat("kn"),
        "fix m_kt all property/global kt peratomtypepair 2 " + mat("kt"),
        "fix m_gn all property/global gamman peratomtypepair 2 " + mat("gamman"),
        "fix m_gt all property/global gammat peratomtypepair 2 " + mat("gammat"),
        "fix m_mu all property/global coefficientFriction peratomtypepair 2 "
        + " ".join(g(mu) for _ in range(4)),
    ]
    return "\n".join(lines) + "\n"


def lammps_pair(e_pp, mu=MU):
    a = pp(e_pp)
    return "pair_style gran/hooke/history %s %s %s %s %s 1" % (
        g(a["kn"]), g(a["kt"]), g(a["gamman"]), g(a["gammat"]), g(mu))


def lammps_wall_args(e_pw, mu=MU):
    b = pw(e_pw)
    return "hooke/history %s %s %s %s %s 1" % (
        g(b["kn"]), g(b["kt"]), g(b["gamman"]), g(b["gammat"]), g(mu))


if __name__ == "__main__":
    print("R = %.6g m, m = %.17g kg" % (R, MASS))
    print("%-6s %-5s %-22s %-22s %-22s %-22s %-22s" % (
        "pair", "e_n", "k_t [N/m]", "gamman [1/s]", "gammat [1/s]", "eta_n [kg/s]", "t_c [s]"))
    for e in (0.5, 0.86, 0.96):
        for name, f in (("p-p", pp), ("p-w", pw)):
            c = f(e)
            print("%-6s %-5s %-22.17g %-22.17g %-22.17g %-22.17g %-22.17g" % (
                name, e, c["kt"], c["gamman"], c["gammat"], c["eta_n"], c["t_c"]))
