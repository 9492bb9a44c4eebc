#!/usr/bin/env python3
"""Compare a cfddem run of a variant of cfddem.toml with a DPMFoam reference
by the rows and tolerances of tests/dpmfoam_riser.rs (which stays the
check of the committed case; this script is for variants, such as another
wall interpolation, run with `cfddem run`).

    python3 compare_run.py RUN_DIR REF_DIR

RUN_DIR: a `cfddem run --out RUN_DIR` folder (reads riser/analysis.json and
riser/profiles.csv); REF_DIR: a folder with the reference's stats.json and
profiles.csv (this folder, or to1.0/). The run's averaging window must be
the reference's. Standard library only."""
import csv
import json
import math
import os
import sys

K_SE = 3.0
# (relative to the DPMFoam value, absolute), as in tests/dpmfoam_riser.rs.
ALLOW = {"holdup": (0.20, 0.0), "dp": (0.20, 2.0), "flux": (0.30, 0.5), "zone": (0.25, 0.002)}
ZONE_ROWS = 20


def main():
    run, ref = sys.argv[1], sys.argv[2]
    a = json.load(open(os.path.join(run, "riser", "analysis.json")))
    s = json.load(open(os.path.join(ref, "stats.json")))
    if abs(a["start"] - s["avg_start"]) > 1e-9 or abs(a["end"] - s["end"]) > 1e-6:
        sys.exit(f"windows differ: run {a['start']}-{a['end']} s, reference {s['avg_start']}-{s['end']} s")
    rows = []

    def row(name, cf, cse, of, ose, allow):
        tol = K_SE * math.hypot(cse, ose) + allow[0] * abs(of) + allow[1]
        rows.append(abs(cf - of) <= tol)
        print(f"{name:<24} {cf:>11.4e} ± {cse:<8.2e} {of:>11.4e} ± {ose:<8.2e} {cf - of:>11.3e} {tol:>10.3e}  "
              f"{'pass' if rows[-1] else 'FAIL'}")

    print(f"{'quantity':<24} {'cfddem mean ± se':>22} {'DPMFoam mean ± se':>22} {'difference':>11} {'tolerance':>10}  result")
    row("holdup (-)", a["holdup"]["mean"], a["holdup"]["se"], s["holdup"]["mean"], s["holdup"]["se"], ALLOW["holdup"])
    row("dp bottom..row130 (Pa)", a["dp"]["mean"], a["dp"]["se"], s["dp_Pa"]["mean"], s["dp_Pa"]["se"], ALLOW["dp"])
    row("outlet flux (kg/m2s)", a["outlet_flux"]["mean"], a["outlet_flux"]["se"],
        s["outlet_flux_kg_m2s"]["mean"], s["outlet_flux_kg_m2s"]["se"], ALLOW["flux"])
    cf_phi = [float(r["phi"]) for r in csv.DictReader(open(os.path.join(run, "riser", "profiles.csv")))]
    ref_rows = [r for r in csv.DictReader(open(os.path.join(ref, "profiles.csv")))]
    if len(cf_phi) != len(ref_rows):
        sys.exit(f"profile rows differ: {len(cf_phi)} against {len(ref_rows)}")
    for z0 in range(0, len(ref_rows), ZONE_ROWS):
        zone = ref_rows[z0:z0 + ZONE_ROWS]
        n = len(zone)
        of = sum(float(r["phi"]) for r in zone) / n
        se = sum(float(r["phi_se"]) for r in zone) / n  # cfddem's se taken equal (as the test)
        cf = sum(cf_phi[z0:z0 + n]) / n
        lo, hi = float(zone[0]["z"]) - 0.00125, float(zone[-1]["z"]) + 0.00125
        row(f"phi z {lo:.3f}..{hi:.3f} m", cf, se, of, se, ALLOW["zone"])
    print(f"{sum(rows)} of {len(rows)} rows pass")


if __name__ == "__main__":
    main()
