#!/usr/bin/env python3
"""Time-averaged gas velocity and solids fraction across the riser (per x
cell and per y cell) in DPMFoam and in cfddem, over a height range.

    python3 lateral_profiles.py --dpm RUN_DIR --cfddem OUT/riser/averages.vti
                                [--z 0.1 0.3] [--times 0.3 0.6 0.005]

DPMFoam: the mean of U.air (z component) and 1 - alpha.air over the written
time folders t0, t0 + dt, ..., t1 of RUN_DIR (run.sh's
`_work/riser_small_dpm`, cell centres from `0/C`). cfddem: the run's
time-averaged `gas_velocity` and `phi` (`riser/averages.vti`, averaged from
`analysis.start`). Both are means over the cells whose centres lie in the z
range and, per x cell, over y (per y cell, over x). Standard library only.
"""

import argparse
import collections
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import foamio  # noqa: E402
import feed_speeds  # noqa: E402

NX, NY = 28, 5
HX, HY = 0.0025, 0.0012  # m


def vti_grid(head):
    """Cell counts and spacing (m) of a .vti header."""
    ext = [int(v) for v in re.search(r'WholeExtent="([^"]+)"', head).group(1).split()]
    h = [float(v) for v in re.search(r'Spacing="([^"]+)"', head).group(1).split()]
    return (ext[1], ext[3], ext[5]), h


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dpm", required=True)
    ap.add_argument("--cfddem", required=True)
    ap.add_argument("--z", nargs=2, type=float, default=[0.1, 0.3])
    ap.add_argument("--times", nargs=3, type=float, default=[0.3, 0.6, 0.005])
    a = ap.parse_args()
    z0, z1 = a.z
    t0, t1, dt = a.times
    times = ["%g" % (t0 + dt * i) for i in range(int(round((t1 - t0) / dt)) + 1)]

    cc = foamio.read_internal_field(os.path.join(a.dpm, "0", "C"))
    sel = [n for n, c in enumerate(cc) if z0 <= c[2] < z1]
    ix = {n: min(int(cc[n][0] / HX), NX - 1) for n in sel}
    iy = {n: min(int(cc[n][1] / HY), NY - 1) for n in sel}
    dw = [collections.defaultdict(float) for _ in range(2)]
    dp = [collections.defaultdict(float) for _ in range(2)]
    dn = [collections.defaultdict(int) for _ in range(2)]
    for t in times:
        u = foamio.read_internal_field(os.path.join(a.dpm, t, "U.air"), len(cc))
        al = foamio.read_internal_field(os.path.join(a.dpm, t, "alpha.air"), len(cc))
        for n in sel:
            for s, key in ((0, ix[n]), (1, iy[n])):
                dw[s][key] += u[n][2]
                dp[s][key] += 1.0 - al[n]
                dn[s][key] += 1

    head, arr = feed_speeds.vtk_appended(a.cfddem)
    (nx, ny, nz), (_, _, hz) = vti_grid(head)
    gv, phi = arr("gas_velocity"), arr("phi")
    cw = [collections.defaultdict(list) for _ in range(2)]
    cp = [collections.defaultdict(list) for _ in range(2)]
    for k in range(nz):
        if not (z0 <= (k + 0.5) * hz < z1):
            continue
        for j in range(ny):
            for i in range(nx):
                c = i + nx * (j + ny * k)
                for s, key in ((0, i), (1, j)):
                    cw[s][key].append(gv[c][2])
                    cp[s][key].append(phi[c][0])

    def mean(v):
        return sum(v) / len(v)

    print(f"time means over z {z0}-{z1} m: gas w (m/s) and solids fraction phi;"
          f" DPMFoam {len(times)} folders {times[0]}-{times[-1]} s, cfddem {os.path.basename(a.cfddem)}")
    for s, name, count in ((0, "x", nx), (1, "y", ny)):
        print(f"{name}-cell  DPMFoam w  cfddem w  DPMFoam phi  cfddem phi")
        for i in range(count):
            print(f"{i:6d} {dw[s][i] / dn[s][i]:10.3f} {mean(cw[s][i]):9.3f} {dp[s][i] / dn[s][i]:12.4f} "
                  f"{mean(cp[s][i]):11.4f}")


if __name__ == "__main__":
    main()
