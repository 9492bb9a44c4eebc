#!/usr/bin/env python3
"""The gas velocity DPMFoam's parcels see (its `cellPoint` interpolation,
rebuilt here) against the velocity of the cell they are in.

    python3 seen_gas.py RUN_DIR [--times 0.4 0.5 0.6] [--z 0.1 0.3]

`cellPoint` (OpenFOAM) interpolates linearly inside the tetrahedron of the
cell centre and one triangle of a cell face, with the cell's value at the
centre and point values at the vertices; the point values come from
`volPointInterpolation`: inside the mesh the inverse-distance mean of the
cells around the point (on this uniform grid the plain mean of the eight),
on a boundary the patch's value (0 on the no-slip walls). Rebuilt for this
uniform block mesh (28 x 5 x 160 cells, 2.5 x 1.2 x 2.5 mm): the pyramid
of the face the parcel lies towards, then the triangle; a face splits into
two triangles along one diagonal, which one depends on OpenFOAM's point
order, so both are computed and their mean is reported (the two differ by
the column `diag`). Only the z component, and only parcels in the z range
whose tetrahedron has no inlet or outlet point. Standard library only.
"""

import argparse
import collections
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import foamio  # noqa: E402
import feed_speeds  # noqa: E402

NX, NY, NZ = 28, 5, 160
H = (0.0025, 0.0012, 0.0025)  # m


def cell_of(x):
    """(i, j, k) of the cell holding the point x (m)."""
    return tuple(min(int(x[d] / H[d]), (NX, NY, NZ)[d] - 1) for d in range(3))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--times", nargs="*", default=["0.4", "0.5", "0.6"])
    ap.add_argument("--z", nargs=2, type=float, default=[0.1, 0.3])
    a = ap.parse_args()
    cc = foamio.read_internal_field(os.path.join(a.run, "0", "C"))
    index = {cell_of(c): n for n, c in enumerate(cc)}
    acc = collections.defaultdict(lambda: [0, 0.0, 0.0, 0.0, 0.0])  # n, seen, cell, diag spread, v_p
    for t in a.times:
        u = foamio.read_internal_field(os.path.join(a.run, t, "U.air"), len(cc))
        w = {ijk: u[n][2] for ijk, n in index.items()}
        pw = {}

        def point(i, j, k):
            if (i, j, k) not in pw:
                if i in (0, NX) or j in (0, NY) or k == NZ:
                    pw[(i, j, k)] = 0.0  # no-slip walls (the outlet is above the z range)
                else:
                    pw[(i, j, k)] = sum(w[(i - a_, j - b_, k - c_)] for a_ in (0, 1) for b_ in (0, 1)
                                        for c_ in (0, 1)) / 8.0
            return pw[(i, j, k)]

        pos, vel, _ = feed_speeds.read_dpm(os.path.join(a.run, t))
        for p, v in zip(pos, vel):
            if not (a.z[0] <= p[2] < a.z[1]):
                continue
            ijk = cell_of(p)
            s = [(p[d] - (ijk[d] + 0.5) * H[d]) / (0.5 * H[d]) for d in range(3)]  # -1..1
            d0 = max(range(3), key=lambda d: abs(s[d]))
            tt = abs(s[d0])
            if tt == 0.0:
                seen = [w[ijk]] * 2
            else:
                side = 1 if s[d0] > 0 else 0
                o = [d for d in range(3) if d != d0]
                uu, vv = s[o[0]] / tt, s[o[1]] / tt  # on the face, -1..1

                def corner(cu, cv):
                    q = [0, 0, 0]
                    q[d0] = ijk[d0] + side
                    q[o[0]] = ijk[o[0]] + (1 if cu > 0 else 0)
                    q[o[1]] = ijk[o[1]] + (1 if cv > 0 else 0)
                    return point(*q)

                A, B, C, D = corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)
                x, y = (uu + 1) / 2, (vv + 1) / 2
                f1 = (A + (B - A) * x + (C - B) * y) if x >= y else (A + (D - A) * y + (C - D) * x)
                f2 = (B + (A - B) * (1 - x) + (D - A) * y) if x + y <= 1 else (C + (D - C) * (1 - x) + (B - C) * (1 - y))
                seen = [(1 - tt) * w[ijk] + tt * f for f in (f1, f2)]
            keys = [("all", ""), ("y", ijk[1])]
            if ijk[0] in (0, NX - 1):
                keys.append(("x", "wall cells"))
            else:
                keys.append(("x", "inner cells"))
            for key in keys:
                r = acc[key]
                r[0] += 1
                r[1] += 0.5 * (seen[0] + seen[1])
                r[2] += w[ijk]
                r[3] += abs(seen[0] - seen[1])
                r[4] += v[2]
    print(f"DPMFoam parcels in z {a.z[0]}-{a.z[1]} m, t = {' '.join(a.times)} s: mean gas w seen "
          "(cellPoint), of their cell, and the parcels' own w (m/s)")
    print("group            parcels   w seen   w cell   seen/cell   diag   parcel w")
    for key in sorted(acc, key=str):
        n, sw, cw, dg, vp = acc[key]
        print(f"{key[0]:>3} {str(key[1]):<12} {n:7d} {sw / n:8.3f} {cw / n:8.3f} {sw / cw:10.3f} {dg / n:6.3f} {vp / n:+9.3f}")


if __name__ == "__main__":
    main()
