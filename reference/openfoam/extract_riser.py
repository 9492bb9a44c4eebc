#!/usr/bin/env python3
"""Extract the empty-riser results from an OpenFOAM run folder.

usage: extract_riser.py WORKCASE OUTDIR --version V --solver S --commands C...
Writes OUTDIR/profiles.csv, pressure.csv, steps.csv, stats.json, meta.json.
"""
import argparse
import datetime
import json
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import foamio  # noqa: E402

RHO = 1.2            # kg/m3, kinematic p -> Pa
U_IN = 5.95          # m/s
X, Y = 0.07, 0.006   # cross-section, m
Y_MID = 0.003
HEIGHTS = (0.5, 1.0)
SECTIONS = (0.1, 1.4)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work")
    ap.add_argument("out")
    ap.add_argument("--version", default="OpenFOAM v1912")
    ap.add_argument("--solver", default="icoFoam")
    ap.add_argument("--commands", nargs="*", default=[])
    a = ap.parse_args()
    w, out = a.work, a.out
    os.makedirs(out, exist_ok=True)

    tval, tname = foamio.time_dirs(w)[-1]
    C = foamio.read_internal_field(os.path.join(w, tname, "C"))
    n = len(C)
    U = foamio.read_internal_field(os.path.join(w, tname, "U"), n)
    p = foamio.read_internal_field(os.path.join(w, tname, "p"), n)

    # ---- (a) velocity profiles at mid-depth
    ys = sorted({round(c[1], 9) for c in C})
    ymid = min(ys, key=lambda y: abs(y - Y_MID))
    zs = sorted({round(c[2], 9) for c in C})
    rows = []
    for h in HEIGHTS:
        dmin = min(abs(z - h) for z in zs)
        for z in [z for z in zs if abs(abs(z - h) - dmin) < 1e-9]:
            sel = [i for i in range(n)
                   if abs(C[i][1] - ymid) < 1e-9 and abs(C[i][2] - z) < 1e-9]
            sel.sort(key=lambda i: C[i][0])
            for i in sel:
                rows.append((h, C[i][2], C[i][0], U[i][2], U[i][0]))
    with open(os.path.join(out, "profiles.csv"), "w") as f:
        f.write("height_m,x_m,uz_m_s,ux_m_s,target_height_m,y_m\n")
        for h, z, x, uz, ux in rows:
            f.write("%.6f,%.6f,%.8g,%.8g,%.3f,%.6f\n" % (z, x, uz, ux, h, ymid))

    # ---- (b) pressure: function-object time series
    pp = os.path.join(w, "postProcessing")

    def series(name, fname):
        d = os.path.join(pp, name)
        sub = sorted(os.listdir(d), key=float)[0]
        return {round(r[0], 9): r[1] for r in foamio.read_dat(os.path.join(d, sub, fname))}

    p_in = series("pInlet", "surfaceFieldValue.dat")
    p_out = series("pOutlet", "surfaceFieldValue.dat")
    q_out = series("flowOutlet", "surfaceFieldValue.dat")
    p_a = series("pZ0p1", "volFieldValue.dat")
    p_b = series("pZ1p4", "volFieldValue.dat")
    ts = sorted(set(p_in) & set(p_out) & set(p_a) & set(p_b))
    with open(os.path.join(out, "pressure.csv"), "w") as f:
        f.write("t,p_in_minus_out_Pa,p_z0.1_minus_z1.4_Pa\n")
        for t in ts:
            f.write("%.6f,%.8g,%.8g\n" % (t, RHO * (p_in[t] - p_out[t]), RHO * (p_a[t] - p_b[t])))
    tl = min(ts, key=lambda t: abs(t - tval))  # sample at the field time

    # cross-check from the final fields (equal cell volumes and face areas)
    zmin = min(zs)
    inlet_cells = [p[i] for i in range(n) if abs(C[i][2] - zmin) < 1e-9]
    def sec(zc):
        v = [p[i] for i in range(n) if abs(C[i][2] - zc) < 0.5 * 0.0025 + 1e-6]
        return sum(v) / len(v), len(v)
    pa, na = sec(SECTIONS[0])
    pb, nb = sec(SECTIONS[1])

    # ---- solver log: time per step, pressure iterations
    steps = foamio.parse_solver_log(os.path.join(w, "log.icoFoam"))
    prev_e, prev_c = 0.0, 0.0
    table = []
    for k, s in enumerate(steps, 1):
        pits = [it for (_, fld, it, _, _) in s["solves"] if fld == "p"]
        table.append((k, s["t"], s["exec"] - prev_e, s["clock"] - prev_c, pits, s.get("co_max")))
        prev_e, prev_c = s["exec"], s["clock"]
    with open(os.path.join(out, "steps.csv"), "w") as f:
        f.write("step,t,exec_s,clock_s,p_iters_corr1,p_iters_final,courant_max\n")
        for k, t, de, dc, pits, co in table:
            f.write("%d,%.6f,%.4f,%.1f,%d,%d,%.4f\n" % (k, t, de, dc, pits[0], pits[-1], co))
    exec_s = [r[2] for r in table]
    it1 = [r[4][0] for r in table]
    itf = [r[4][-1] for r in table]
    last = table[len(table) // 2:]

    def tstats(v):
        return {"mean": statistics.mean(v), "median": statistics.median(v),
                "min": min(v), "max": max(v)}

    psolver = steps[-1]["solves"]
    win = [t for t in ts if t >= tval - 0.01 - 1e-9]
    def wstats(vals):
        m = statistics.mean(vals)
        return {"mean": m, "std": statistics.pstdev(vals), "min": min(vals), "max": max(vals)}
    stats = {
        "case": "empty_riser",
        "solver": a.solver,
        "final_time_s": tval,
        "n_steps": len(table),
        "rho_kg_m3": RHO,
        "p_in_minus_out_Pa": RHO * (p_in[tl] - p_out[tl]),
        "p_z0.1_minus_z1.4_Pa": RHO * (p_a[tl] - p_b[tl]),
        "last_0.01s_window": {
            "t_from": win[0], "t_to": win[-1], "n_samples": len(win),
            "p_in_minus_out_Pa": wstats([RHO * (p_in[t] - p_out[t]) for t in win]),
            "p_z0.1_minus_z1.4_Pa": wstats([RHO * (p_a[t] - p_b[t]) for t in win]),
        },
        "p_in_minus_out_Pa_from_fields": RHO * (sum(inlet_cells) / len(inlet_cells) - 0.0),
        "p_z0.1_minus_z1.4_Pa_from_fields": RHO * (pa - pb),
        "pressure_gradient_z0.1_to_z1.4_Pa_per_m": RHO * (pa - pb) / (SECTIONS[1] - SECTIONS[0]),
        "section_cells": [na, nb],
        "time_of_final_pressure_sample_s": tl,
        "outlet_flow_m3_s": q_out[tl],
        "inlet_flow_m3_s": U_IN * X * Y,
        "s_per_step_exec": tstats(exec_s),
        "s_per_step_exec_second_half": tstats([r[2] for r in last]),
        "s_per_step_note": "ExecutionTime (CPU seconds) differences from log.icoFoam, "
                           "1 core, nice -n 10, machine shared with other jobs",
        "p_solver_last_step": sorted({sv[0] for sv in psolver if sv[1] == "p"}),
        "p_iterations_per_step": {
            "corrector1_relTol0.05": tstats(it1),
            "final_corrector_relTol0": tstats(itf),
            "total": tstats([x + y for x, y in zip(it1, itf)]),
            "second_half_total_mean": statistics.mean([r[4][0] + r[4][-1] for r in last]),
        },
        "courant_max_last_step": table[-1][5],
        "files": ["profiles.csv", "pressure.csv", "steps.csv", "stats.json", "meta.json"],
    }
    with open(os.path.join(out, "stats.json"), "w") as f:
        json.dump(stats, f, indent=2)
        f.write("\n")

    meta = {
        "case": "empty_riser",
        "openfoam": a.version,
        "build": foamio.build_line(os.path.join(w, "log.icoFoam")),
        "solver": a.solver,
        "run_started": foamio.run_start(os.path.join(w, "log.icoFoam")),
        "commands": a.commands,
        "run_folder": "reference/openfoam/_work/%s (not committed)" % os.path.basename(os.path.normpath(w)),
        "extracted_utc": datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
        "extraction": "python3 reference/openfoam/extract_riser.py (standard library): "
                      "profiles from the final time folder (U, C); pressure time series "
                      "from the functionObjects pInlet/pOutlet (surfaceFieldValue "
                      "areaAverage) and pZ0p1/pZ1p4 (volFieldValue volAverage over the "
                      "two cell rows either side of z = 0.1 and 1.4 m), times rho = 1.2; "
                      "step times and iterations from log.icoFoam",
    }
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    print("empty_riser: t=%g dp_in_out=%.3f Pa dp_0.1_1.4=%.3f Pa, %.3f s/step, p iters %.1f"
          % (tval, stats["p_in_minus_out_Pa"], stats["p_z0.1_minus_z1.4_Pa"],
             stats["s_per_step_exec"]["mean"], stats["p_iterations_per_step"]["total"]["mean"]))


if __name__ == "__main__":
    main()
