#!/usr/bin/env python3
"""Particle speeds in the feed zone of the reduced riser: DPMFoam's parcels
(by age and by height) and cfddem's particles (by height).

    python3 feed_speeds.py --dpm RUN_DIR [--times 0.4 0.5 0.6]
                           [--cfddem OUT/vtk/particles_NNNNN.vtp]

RUN_DIR is a DPMFoam run folder of this case (run.sh's
`_work/riser_small_dpm`); its time folders' `lagrangian/kinematicCloud`
(positions, U, age) are read. The cfddem file is the particle frame that
`cfddem run cfddem.toml` writes at its end (`output.vtk_interval = 0`: the
first and the last frame). Standard library only.

What it shows: a bead fed at 0.01 m/s that only the gas lifts gains a few
cm/s in its first milliseconds (net upward force of a few m/s^2). Parcels
that move at metres per second within milliseconds of their injection were
thrown by a contact, which in the feed zone means a parcel injected into
another (an overlap at injection).
"""

import argparse
import math
import os
import re
import statistics as st
import struct

Z_BINS = [(0.0, 0.0025), (0.0025, 0.01), (0.01, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.4)]
AGE_BINS = [(0.0, 0.002), (0.002, 0.005), (0.005, 0.01), (0.01, 0.02), (0.02, 0.04)]
FAST = 0.5  # m/s: a fresh parcel this fast was thrown (age table)
FAST_Z = 2.0  # m/s: faster than any bead the gas carries here (height table)


def _foam_list(path):
    text = open(path).read()
    i = text.index("\n(\n")
    n = int(text[:i].split()[-1])
    return text[i + 3:].split("\n")[:n]


def _vec(line):
    return tuple(float(v) for v in line.replace("(", " ").replace(")", " ").split()[:3])


def read_dpm(folder):
    c = os.path.join(folder, "lagrangian", "kinematicCloud")
    pos = [_vec(s) for s in _foam_list(os.path.join(c, "positions"))]
    vel = [_vec(s) for s in _foam_list(os.path.join(c, "U"))]
    age = [float(s) for s in _foam_list(os.path.join(c, "age"))]
    return pos, vel, age


def vtk_appended(path):
    """A VTK XML file with raw appended data (cfddem's .vtp and .vti): its
    header text and a function returning a named array as tuples of its
    components."""
    raw = open(path, "rb").read()
    head = raw[:raw.index(b"<AppendedData")].decode()
    start = raw.index(b"_", raw.index(b'encoding="raw">')) + 1

    def array(name):
        m = re.search(r'type="(\w+)" Name="%s" NumberOfComponents="(\d+)" format="appended" offset="(\d+)"'
                      % name, head)
        kind, comps, off = m.group(1), int(m.group(2)), int(m.group(3))
        p = start + off
        nbytes = struct.unpack("<Q", raw[p:p + 8])[0]
        v = struct.unpack("<%d%s" % (nbytes // 8, {"Float64": "d", "Int64": "q"}[kind]), raw[p + 8:p + 8 + nbytes])
        return [v[i * comps:(i + 1) * comps] for i in range(len(v) // comps)]

    return head, array


def read_vtp(path):
    _, array = vtk_appended(path)
    return array("Points"), array("velocity")


def speed(u):
    return math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)


def by_height(label, pos, vel):
    print(f"{label}: {len(pos)} particles")
    print("  z range (m)        n   w mean   w med  |v| mean  |v| max  frac |v|>%.1f" % FAST_Z)
    for lo, hi in Z_BINS:
        s = [(p, u) for p, u in zip(pos, vel) if lo <= p[2] < hi]
        if not s:
            continue
        w = [u[2] for _, u in s]
        sp = [speed(u) for _, u in s]
        print(f"  {lo:.4f}-{hi:.4f} {len(s):6d} {st.mean(w):+8.3f} {st.median(w):+7.3f} {st.mean(sp):8.3f} "
              f"{max(sp):8.2f} {sum(x > FAST_Z for x in sp) / len(sp):10.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dpm", help="DPMFoam run folder")
    ap.add_argument("--times", nargs="*", default=["0.4", "0.5", "0.6"], help="time folders to pool")
    ap.add_argument("--cfddem", help="cfddem particle frame (.vtp)")
    a = ap.parse_args()
    if a.dpm:
        pooled = []
        for t in a.times:
            pos, vel, age = read_dpm(os.path.join(a.dpm, t))
            by_height(f"DPMFoam t = {t} s", pos, vel)
            pooled += list(zip(pos, vel, age))
        print(f"DPMFoam parcels by age, pooled over t = {' '.join(a.times)} s")
        print("  age (ms)      n  frac |v|>%.1f  |v| median  |v| max  z median (mm)  w median of the slow" % FAST)
        for lo, hi in AGE_BINS:
            s = [r for r in pooled if lo <= r[2] < hi]
            if not s:
                continue
            sp = sorted(speed(u) for _, u, _ in s)
            slow = [u[2] for _, u, _ in s if speed(u) <= FAST]
            print(f"  {lo * 1e3:4.0f}-{hi * 1e3:3.0f} {len(s):7d} {sum(x > FAST for x in sp) / len(sp):12.3f} "
                  f"{st.median(sp):11.3f} {sp[-1]:8.2f} {st.median(p[2] for p, _, _ in s) * 1e3:14.2f} "
                  f"{(st.median(slow) if slow else float('nan')):+10.3f}")
    if a.cfddem:
        pos, vel = read_vtp(a.cfddem)
        by_height(f"cfddem {os.path.basename(a.cfddem)}", pos, vel)


if __name__ == "__main__":
    main()
