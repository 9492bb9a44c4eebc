#!/usr/bin/env python3
"""Extract the scalar-transport profiles from an OpenFOAM run folder.

usage: extract_scalar.py WORKCASE OUTDIR --version V --solver S --commands C...
Writes OUTDIR/profile.csv (t = 3 s), profile_t1.csv (t = 1 s), stats.json,
meta.json. T_analytic is the Ogata-Banks solution for a semi-infinite
domain (Dirichlet T = 1 at x = 0), given for orientation only.
"""
import argparse
import datetime
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import foamio  # noqa: E402

UX, D = 0.1, 1e-3


def analytic(x, t):
    s = 2.0 * math.sqrt(D * t)
    return 0.5 * (math.erfc((x - UX * t) / s) + math.exp(UX * x / D) * math.erfc((x + UX * t) / s))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work")
    ap.add_argument("out")
    ap.add_argument("--version", default="OpenFOAM v1912")
    ap.add_argument("--solver", default="scalarTransportFoam")
    ap.add_argument("--commands", nargs="*", default=[])
    a = ap.parse_args()
    w, out = a.work, a.out
    os.makedirs(out, exist_ok=True)
    C = foamio.read_internal_field(os.path.join(w, "0", "C"))
    n = len(C)
    order = sorted(range(n), key=lambda i: C[i][0])
    times = dict((v, name) for v, name in foamio.time_dirs(w))
    stats = {"case": "scalar_transport", "solver": a.solver, "n_cells": n}
    for t, fname in ((3.0, "profile.csv"), (1.0, "profile_t1.csv")):
        name = times[min(times, key=lambda v: abs(v - t))]
        T = foamio.read_internal_field(os.path.join(w, name, "T"), n)
        err = []
        with open(os.path.join(out, fname), "w") as f:
            f.write("x_m,T,T_analytic\n")
            for i in order:
                x = C[i][0]
                ta = analytic(x, t)
                err.append(T[i] - ta)
                f.write("%.6f,%.12g,%.12g\n" % (x, T[i], ta))
        mass = sum(T) * (1.0 / n)
        stats["t=%g" % t] = {
            "time_folder": name,
            "integral_T_dx": mass,
            "max_abs_diff_to_analytic": max(abs(e) for e in err),
            "rms_diff_to_analytic": math.sqrt(sum(e * e for e in err) / n),
            "T_min": min(T), "T_max": max(T),
        }
    steps = foamio.parse_solver_log(os.path.join(w, "log.scalarTransportFoam"))
    stats["n_steps"] = len(steps)
    stats["T_solver_iterations_max"] = max(s["solves"][0][2] for s in steps)
    with open(os.path.join(out, "stats.json"), "w") as f:
        json.dump(stats, f, indent=2)
        f.write("\n")
    meta = {
        "case": "scalar_transport",
        "openfoam": a.version,
        "build": foamio.build_line(os.path.join(w, "log.scalarTransportFoam")),
        "solver": a.solver,
        "run_started": foamio.run_start(os.path.join(w, "log.scalarTransportFoam")),
        "commands": a.commands,
        "run_folder": "reference/openfoam/_work/scalar_transport (not committed)",
        "extracted_utc": datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
        "extraction": "python3 reference/openfoam/extract_scalar.py (standard library): "
                      "T at cell centres (C from writeCellCentres) from time folders 1 and 3",
    }
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    print("scalar_transport: %s" % json.dumps({k: v for k, v in stats.items() if k.startswith("t=")}))


if __name__ == "__main__":
    main()
