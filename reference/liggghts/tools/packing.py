#!/usr/bin/env python3
"""Packing case: settle 20,000 particles under gravity with LIGGGHTS 3.8.0, then
extract packing.csv, packing_stats.json, packing_final.csv and meta.json.

usage: packing.py run [--steps N] [--n N] [--dir packing]   (run + extract)
       packing.py extract [--dir packing]                  (extract only)
       packing.py stats FINALCSV                            (print stats of a bed CSV)
Python standard library only.
"""
import argparse
import csv
import datetime
import json
import math
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import params as P  # noqa: E402
from collide import tool_version  # noqa: E402
import bed_input  # noqa: E402

ROOT = os.path.dirname(HERE)
HEADER = ["id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius"]


def parse_thermo(logfile):
    """Rows (step, ke_trans, ke_rot, ke_total) of every thermo block; the last
    'Loop time' line's seconds for the first (real) run."""
    rows, loops = [], []
    cols = None
    with open(logfile) as f:
        for line in f:
            parts = line.split()
            if parts[:2] == ["Step", "Atoms"]:
                cols = parts
                continue
            if line.startswith("Loop time"):
                loops.append(float(parts[3]))
                cols = None
                continue
            if cols and len(parts) == len(cols):
                try:
                    vals = [float(v) for v in parts]
                except ValueError:
                    continue
                rows.append((int(vals[0]), vals[2], vals[3], vals[4]))
    return rows, loops


def read_dump(path):
    with open(path) as f:
        lines = f.read().splitlines()
    i = lines.index([l for l in lines if l.startswith("ITEM: ATOMS")][0])
    out = []
    for l in lines[i + 1:]:
        if l.strip():
            v = l.split()
            out.append([int(v[0])] + [float(c) for c in v[1:]])
    out.sort(key=lambda r: r[0])
    return out


def write_bed_csv(path, atoms):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(HEADER)
        for a in atoms:
            w.writerow([a[0]] + ["%.17g" % c for c in a[1:]])


def read_bed_csv(path):
    with open(path) as f:
        return [[int(r["id"])] + [float(r[k]) for k in HEADER[1:]] for r in csv.DictReader(f)]


def percentile(sorted_vals, q):
    # linear interpolation between closest ranks (numpy's default 'linear')
    pos = (len(sorted_vals) - 1) * q
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(sorted_vals) - 1)
    return sorted_vals[lo] + (sorted_vals[hi] - sorted_vals[lo]) * (pos - lo)


def bed_stats(atoms, lx=0.07, ly=0.006):
    zs = sorted(a[3] for a in atoms)
    r = atoms[0][10]
    h = percentile(zs, 0.99) + r
    lo, hi = 0.25 * h, 0.75 * h
    vol = sum(4.0 / 3.0 * math.pi * a[10] ** 3 for a in atoms if lo <= a[3] <= hi)
    phi = vol / (lx * ly * 0.5 * h)
    ke = sum(0.5 * P.RHO * 4.0 / 3.0 * math.pi * a[10] ** 3 * (a[4] ** 2 + a[5] ** 2 + a[6] ** 2)
             + 0.5 * 0.4 * P.RHO * 4.0 / 3.0 * math.pi * a[10] ** 5 * (a[7] ** 2 + a[8] ** 2 + a[9] ** 2)
             for a in atoms)
    return dict(n_particles=len(atoms), bed_height_H=h, solid_fraction=phi,
                solid_fraction_window=[lo, hi], z_p99=percentile(zs, 0.99), z_max=zs[-1],
                ke_from_final_state=ke)


def run(d, steps, n):
    os.makedirs(d, exist_ok=True)
    subprocess.run([sys.executable, os.path.join(HERE, "make_init.py"), "lattice", "--n", str(n),
                    "--out", os.path.join(d, "init")], check=True, stdout=subprocess.DEVNULL)
    deck = bed_input.liggghts("init.data", steps, 200, "final_dump.txt", 1,
                              boxfile=os.path.join(d, "init.data"))
    with open(os.path.join(d, "in.liggghts"), "w") as f:
        f.write(deck)
    cmd = ["nice", "-n", "10", "liggghts", "-in", "in.liggghts", "-log", "log.liggghts"]
    t0 = time.time()
    with open(os.path.join(d, "screen.txt"), "w") as scr:
        subprocess.run(cmd, cwd=d, stdout=scr, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                       check=True)
    wall = time.time() - t0
    with open(os.path.join(d, "wall_time.json"), "w") as f:
        json.dump({"wall_time_s": wall, "command": " ".join(cmd), "steps": steps,
                   "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")},
                  f, indent=2)
        f.write("\n")


def extract(d):
    rows, loops = parse_thermo(os.path.join(d, "log.liggghts"))
    with open(os.path.join(d, "packing.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", "kinetic_energy", "ke_translational", "ke_rotational"])
        seen = set()
        for step, ket, ker, ke in rows:
            if step in seen:
                continue
            seen.add(step)
            w.writerow(["%.10g" % (step * bed_input.DT), "%.17g" % ke, "%.17g" % ket, "%.17g" % ker])
    atoms = read_dump(os.path.join(d, "final_dump.txt"))
    write_bed_csv(os.path.join(d, "packing_final.csv"), atoms)
    st = bed_stats(atoms)
    wt = json.load(open(os.path.join(d, "wall_time.json")))
    last = rows[-1]
    st.update(final_time_s=last[0] * bed_input.DT, final_ke_J=last[3], steps=wt["steps"],
              dt=bed_input.DT, liggghts_wall_time_s=wt["wall_time_s"],
              liggghts_loop_time_s=loops[0] if loops else None,
              t_ke_first_below_1e_8=next((s * bed_input.DT for s, _, _, k in rows
                                             if k < 1e-8 and s > 0), None))
    with open(os.path.join(d, "packing_stats.json"), "w") as f:
        json.dump(st, f, indent=2)
        f.write("\n")
    meta = {
        "tool": "liggghts",
        "version": tool_version("liggghts"),
        "command": "cd packing && " + wt["command"],
        "date": wt["date"],
        "extraction": "tools/packing.py extract: packing.csv from the thermo lines of log.liggghts "
                      "(t = step*dt, kinetic_energy = ke + erotate/sphere, total over all particles, J); "
                      "packing_final.csv from final_dump.txt (dump custom after the run, %.17g, sorted by id); "
                      "packing_stats.json: H = 99th percentile (linear interpolation) of centre z + R, "
                      "solid fraction = volume of particles with centre z in [0.25H, 0.75H] / (0.07*0.006*0.5H)",
        "initial_state": "tools/make_init.py lattice --n %d --out packing/init" % st["n_particles"],
    }
    with open(os.path.join(d, "meta.json"), "w") as f:
        json.dump(meta, f, indent=2)
        f.write("\n")
    print(json.dumps(st, indent=2))


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "extract", "stats"])
    ap.add_argument("file", nargs="?")
    ap.add_argument("--steps", type=int, default=120000)
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--dir", default=os.path.join(ROOT, "packing"))
    a = ap.parse_args()
    if a.what == "run":
        run(a.dir, a.steps, a.n)
        extract(a.dir)
    elif a.what == "extract":
        extract(a.dir)
    else:
        print(json.dumps(bed_stats(read_bed_csv(a.file)), indent=2))
