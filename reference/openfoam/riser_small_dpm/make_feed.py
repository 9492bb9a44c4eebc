#!/usr/bin/env python3
"""Write DPMFoam's solids feed for the reduced riser as a schedule of
`manualInjection` batches at non-overlapping positions.

    python3 make_feed.py CASE_DIR [--end 0.6] [--interval 5e-4] [--seed 1]
    python3 make_feed.py CASE_DIR --patch     # the patchInjection of the earlier runs

Why not `patchInjection`: v1912's `patchInjection` puts each parcel at a
random point of a random feed face, 0.125-0.625 mm above the floor, without
looking at the parcels already there. In this riser the fed beads leave the
floor slowly (a few m/s^2 of net upward force), so a new parcel often lands
inside one fed a few milliseconds earlier, and the linear contact spring
(1600 N/m on 8e-7 kg) throws the pair apart at metres per second: in the
2026-12-21 run with `patchInjection`, 73 % of the parcels younger than 5 ms
moved faster than 0.5 m/s, up to 19 m/s (`feed_speeds.py`, output in
`feed_speeds.txt`), against a few cm/s for a bead that only the gas lifts.
The scene (SCENES.md, and
cfddem's insertion) feeds at random *non-overlapping* positions 2-3 radii
above the floor at 0.01 m/s.

What this writes instead (v1912 has no injection model that checks for
overlaps, so the check is made here, ahead of the run):
- one `manualInjection` model per `interval` (default 0.5 ms, 10 gas
  steps), with SOI = k * interval and floor(R t_{k+1}) - floor(R t_k)
  parcels, R = 0.01344 kg/s / m_p: the same number of parcels as the
  continuous feed at every batch end;
- positions drawn uniformly in cfddem's insertion box (centres a radius from
  the side walls, 2-3 radii above the floor), each rejected and redrawn (up
  to 100 draws, as cfddem) if it comes closer than a diameter to a parcel of
  the same or an earlier batch at that parcel's predicted position; a parcel
  that finds no room goes to the next batch (cfddem defers in the same way);
- the predicted position of an earlier parcel: its fed position raised by
  v0 t + a t^2 / 2 with v0 = 0.01 m/s and a = 4 m/s^2, the median rise of
  the slow (not thrown) parcels of the `patchInjection` run (median w 0.012,
  0.017, 0.056 m/s at ages 0-2, 2-5, 5-10 ms); parcels more than 40 ms old
  are out of reach of the box.
The prediction is a model: a parcel that rises more slowly than predicted,
or was pushed sideways, can still be overlapped, and a few tens of
micrometres of overlap already throw a pair at about a metre per second.
Measured (0.1 s trials, reference/openfoam/README.md): the start is quiet,
but thrown parcels appear from 10 ms on and the feed zone heats up again
(36 % of the parcels younger than 2 ms faster than 0.5 m/s, against 60 %
with `patchInjection`). So this feed is an option of run.sh (FEED=batches),
not the reference's default.

Output in CASE_DIR/constant: `feedPositionsNNNN` (the position lists; v1912
wants a plain word for positionsFile, so no subfolder)
and `feedInjections` (the model dictionaries, #included by
`kinematicCloudProperties`), and `feed_schedule.json` in CASE_DIR (counts,
deferrals).
"""

import argparse
import json
import math
import os
import random

X, Y = 0.07, 0.006  # m, riser cross-section
D = 0.00085  # m, bead diameter
R_P = D / 2
RHO_P = 2500.0  # kg/m3
MASS_RATE = 0.01344  # kg/s, G_s X Y
V0 = 0.01  # m/s, feed velocity (upwards)
A_RISE = 4.0  # m/s2, predicted rise of a fed bead (see above)
T_REACH = 0.040  # s, older parcels are above the box
DRAWS = 100


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case")
    ap.add_argument("--end", type=float, default=0.6, help="s, last batch before this time")
    ap.add_argument("--interval", type=float, default=5e-4, help="s between batches")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--patch", action="store_true",
                    help="write v1912's patchInjection on the feed patch instead (no overlap check)")
    a = ap.parse_args()
    if a.patch:
        write_patch(a.case)
        return

    m_p = RHO_P * math.pi / 6.0 * D**3
    rate = MASS_RATE / m_p  # parcels/s
    rng = random.Random(a.seed)
    lo = (R_P, R_P, 2 * R_P)
    hi = (X - R_P, Y - R_P, 3 * R_P)
    n_batches = int(math.floor(a.end / a.interval + 1e-9))

    const = os.path.join(a.case, "constant")
    os.makedirs(const, exist_ok=True)
    recent = []  # (t_fed, x, y, z)
    carry = 0
    fed = 0
    deferred_total = 0
    max_batch = 0
    models = []
    for k in range(n_batches):
        t = k * a.interval
        due = int(math.floor(rate * (k + 1) * a.interval)) - int(math.floor(rate * k * a.interval))
        want = due + carry
        recent = [p for p in recent if t - p[0] <= T_REACH]
        # Predicted centres of the parcels still in reach, at time t.
        near = []
        for (t0, x, y, z) in recent:
            s = t - t0
            near.append((x, y, z + V0 * s + 0.5 * A_RISE * s * s))
        placed = []
        for _ in range(want):
            for _ in range(DRAWS):
                p = tuple(lo[i] + (hi[i] - lo[i]) * rng.random() for i in range(3))
                if all((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2 >= D * D
                       for q in near):
                    placed.append(p)
                    near.append(p)
                    break
        carry = want - len(placed)
        deferred_total += carry
        fed += len(placed)
        max_batch = max(max_batch, len(placed))
        recent.extend((t, *p) for p in placed)
        if not placed:
            continue
        name = "feedPositions%04d" % k
        with open(os.path.join(const, name), "w") as f:
            f.write("FoamFile { version 2.0; format ascii; class vectorField; object %s; }\n" % name)
            f.write("%d\n(\n" % len(placed))
            for p in placed:
                f.write("(%.9g %.9g %.9g)\n" % p)
            f.write(")\n")
        models.append((name, t))

    with open(os.path.join(const, "feedInjections"), "w") as f:
        f.write("// Written by make_feed.py: %d manualInjection batches, %d parcels.\n"
                % (len(models), fed))
        for name, t in models:
            f.write(
                "%s { type manualInjection; SOI %.9g; massTotal 0; parcelBasisType fixed; "
                "nParticle 1; positionsFile \"%s\"; U0 (0 0 %g); "
                "sizeDistribution { type fixedValue; fixedValueDistribution { value %g; } } }\n"
                % ("batch" + name[len("feedPositions"):], t, name, V0, D))
    summary = {
        "interval_s": a.interval,
        "end_s": a.end,
        "batches": len(models),
        "parcels": fed,
        "parcels_due": int(math.floor(rate * n_batches * a.interval)),
        "largest_batch": max_batch,
        "deferred_at_end": carry,
        "deferrals_summed_over_batches": deferred_total,
        "rate_per_s": rate,
        "rise_model": {"v0_m_s": V0, "a_m_s2": A_RISE, "reach_s": T_REACH},
        "seed": a.seed,
    }
    with open(os.path.join(a.case, "feed_schedule.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary))


def write_patch(case):
    """The feed of the 2026-12-15 and first 2026-12-21 runs: a random point of
    a random `feed` face, 16718.7 parcels/s (= 0.01344 kg/s / m_p)."""
    with open(os.path.join(case, "constant", "feedInjections"), "w") as f:
        f.write(
            "// Written by make_feed.py --patch.\n"
            "feed { type patchInjection; patch feed; SOI 0; duration 100; "
            "parcelBasisType fixed; nParticle 1; massTotal 1.344; parcelsPerSecond 16718.7; "
            "U0 (0 0 %g); flowRateProfile constant 1; "
            "sizeDistribution { type fixedValue; fixedValueDistribution { value %g; } } }\n"
            % (V0, D))
    with open(os.path.join(case, "feed_schedule.json"), "w") as f:
        json.dump({"patchInjection": True}, f)


if __name__ == "__main__":
    main()
