#!/usr/bin/env python3
"""Deterministic initial states for the packing and benchmark cases.

Writes a LAMMPS/LIGGGHTS data file (atom_style sphere, atom ids 1..N, all
type 1, columns: id type diameter density x y z; a Velocities section
id vx vy vz wx wy wz) and a CSV for cfddem with the header
    id,x,y,z,vx,vy,vz,wx,wy,wz,radius
(SI units). Python standard library only; the same arguments always give
byte-identical files.

  lattice: jittered simple-cubic lattice (spacing 1.2 d) starting just above
           the floor z = 0, zero velocities. The jitter is uniform in
           [-0.08 d, 0.08 d] per coordinate, so two particles are at least
           1.2 d - 0.16 d = 1.04 d apart and none is within R of a wall.
  random:  random non-overlapping positions (random sequential addition with a
           cell grid) at a given solid fraction in a closed box of the riser
           cross-section; height H = N V_p / (phi Lx Ly); velocities
           vz = vz0 + N(0,1), vx, vy ~ N(0,1) m/s (seeded draws).
  stack:   replicate a settled bed (CSV) k times in z (copy i shifted by
           i * (zmax + R + gap)); used to make the 80k dense bed from a
           settled 20k bed cheaply (it is settled once more afterwards).

usage:
  make_init.py lattice --n 20000 --out PREFIX [--seed 12345]
  make_init.py random --n 20000 --phi 0.03 --out PREFIX [--seed 4242] [--vz0 5]
  make_init.py stack --csv bed.csv --copies 4 --out PREFIX
  make_init.py csv --csv bed.csv --out PREFIX [--zero-velocity]
writes PREFIX.data and PREFIX.csv and prints the box to stdout (and PREFIX.json).
"""
import argparse
import csv
import json
import math
import os
import random
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import params as P  # noqa: E402

LX = 0.07
LY = 0.006


def lattice(n, seed, spacing_d=1.2, jitter_d=0.08):
    rng = random.Random(seed)
    d, r = P.D, P.R
    s = spacing_d * d
    jit = jitter_d * d

    def count(L):
        # points c + (i - (k-1)/2) s, need |x - wall| >= R + jit (+ a small margin)
        return int(math.floor((L - 2.0 * (r + jit) - 1e-9) / s)) + 1

    nx, ny = count(LX), count(LY)
    xs = [0.5 * LX + (i - 0.5 * (nx - 1)) * s for i in range(nx)]
    ys = [0.5 * LY + (j - 0.5 * (ny - 1)) * s for j in range(ny)]
    z0 = r + jit + 0.02 * d
    pts = []
    k = 0
    while len(pts) < n:
        z = z0 + k * s
        for y in ys:
            for x in xs:
                if len(pts) == n:
                    break
                pts.append([x + rng.uniform(-jit, jit), y + rng.uniform(-jit, jit),
                            z + rng.uniform(-jit, jit)])
        k += 1
    zmax = max(p[2] for p in pts)
    lz = zmax + r + 2.0 * d          # closed box top: a little above the top layer
    vel = [[0.0] * 6 for _ in pts]
    return pts, vel, (LX, LY, lz), dict(nx=nx, ny=ny, layers=k, spacing=s, jitter=jit)


def random_box(n, phi, seed, vz0):
    rng = random.Random(seed)
    d, r = P.D, P.R
    lz = n * P.VOL / (phi * LX * LY)
    cell = d
    ncx, ncy, ncz = int(LX / cell), int(LY / cell), int(lz / cell)
    grid = {}
    pts = []
    tries = 0
    while len(pts) < n:
        tries += 1
        x = rng.uniform(r, LX - r)
        y = rng.uniform(r, LY - r)
        z = rng.uniform(r, lz - r)
        cx, cy, cz = min(int(x / cell), ncx - 1), min(int(y / cell), ncy - 1), min(int(z / cell), ncz - 1)
        ok = True
        for ix in (cx - 1, cx, cx + 1):
            for iy in (cy - 1, cy, cy + 1):
                for iz in (cz - 1, cz, cz + 1):
                    for q in grid.get((ix, iy, iz), ()):
                        p = pts[q]
                        if (p[0] - x) ** 2 + (p[1] - y) ** 2 + (p[2] - z) ** 2 < (d * 1.0001) ** 2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            grid.setdefault((cx, cy, cz), []).append(len(pts))
            pts.append([x, y, z])
    vel = [[rng.gauss(0.0, 1.0), rng.gauss(0.0, 1.0), vz0 + rng.gauss(0.0, 1.0), 0.0, 0.0, 0.0]
           for _ in pts]
    return pts, vel, (LX, LY, lz), dict(phi=phi, tries=tries, vz0=vz0)


def stack(csvfile, copies, gap_d=0.2):
    rows = read_csv(csvfile)
    zmax = max(r[2] for r in rows)
    shift = zmax + P.R + gap_d * P.D
    pts, vel = [], []
    for c in range(copies):
        for r in rows:
            pts.append([r[0], r[1], r[2] + c * shift])
            vel.append([0.0] * 6)
    lz = max(p[2] for p in pts) + P.R + 2.0 * P.D
    return pts, vel, (LX, LY, lz), dict(source=os.path.basename(csvfile), copies=copies, shift=shift)


def from_csv(csvfile, zero_velocity):
    rows = read_csv(csvfile)
    pts = [r[0:3] for r in rows]
    vel = [([0.0] * 6 if zero_velocity else r[3:9]) for r in rows]
    lz = max(p[2] for p in pts) + P.R + 2.0 * P.D
    return pts, vel, (LX, LY, lz), dict(source=os.path.basename(csvfile), zero_velocity=zero_velocity)


def read_csv(path):
    out = []
    with open(path) as f:
        rd = csv.DictReader(f)
        for row in rd:
            out.append([float(row[k]) for k in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius")])
    return out


def g(x):
    return "%.17g" % x


def write(prefix, pts, vel, box, info):
    lx, ly, lz = box
    with open(prefix + ".data", "w") as f:
        f.write("cfddem reference initial state (tools/make_init.py) %s\n\n" % json.dumps(info, sort_keys=True))
        f.write("%d atoms\n2 atom types\n\n" % len(pts))
        f.write("0 %s xlo xhi\n0 %s ylo yhi\n0 %s zlo zhi\n\n" % (g(lx), g(ly), g(lz)))
        f.write("Atoms\n\n")
        for i, p in enumerate(pts):
            f.write("%d 1 %s %s %s %s %s\n" % (i + 1, g(P.D), g(P.RHO), g(p[0]), g(p[1]), g(p[2])))
        f.write("\nVelocities\n\n")
        for i, v in enumerate(vel):
            f.write("%d %s\n" % (i + 1, " ".join(g(c) for c in v)))
    with open(prefix + ".csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius"])
        for i, (p, v) in enumerate(zip(pts, vel)):
            w.writerow([i + 1] + [g(c) for c in p] + [g(c) for c in v] + [g(P.R)])
    meta = dict(n=len(pts), lx=lx, ly=ly, lz=lz, radius=P.R, density=P.RHO, **info)
    with open(prefix + ".json", "w") as f:
        json.dump(meta, f, indent=2, sort_keys=True)
        f.write("\n")
    print(json.dumps(meta, sort_keys=True))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["lattice", "random", "stack", "csv"])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--phi", type=float, default=0.03)
    ap.add_argument("--vz0", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--csv")
    ap.add_argument("--copies", type=int, default=4)
    ap.add_argument("--zero-velocity", action="store_true")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    seed = a.seed
    if a.mode == "lattice":
        seed = 12345 if seed is None else seed
        res = lattice(a.n, seed)
    elif a.mode == "random":
        seed = 4242 if seed is None else seed
        res = random_box(a.n, a.phi, seed, a.vz0)
    elif a.mode == "stack":
        res = stack(a.csv, a.copies)
    else:
        res = from_csv(a.csv, a.zero_velocity)
    info = dict(res[3], mode=a.mode, seed=seed)
    write(a.out, res[0], res[1], res[2], info)


if __name__ == "__main__":
    main()
