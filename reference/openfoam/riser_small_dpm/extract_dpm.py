"""Extract the DPMFoam reduced riser (reference/openfoam/riser_small_dpm)
into profiles.csv, series.csv, stats.json and meta.json (python3 standard
library only).

  python3 extract_dpm.py RUN_DIR OUT_DIR --avg-start 0.06 --version V --commands C...

- series.csv, every gas step, from log.DPMFoam (the cloud info printed at
  the start of each step) and the volFieldValue function objects:
  time, holdup (mass in system / rho_p / domain volume), particles,
  solids_in and solids_out (kg, cumulative: injected, escaped through
  the outlet patch), dp_Pa = 1.2 x (volume mean of the kinematic p over the
  bottom cell row minus over row k = 130), subcycles, exec_s.
- profiles.csv: per cell row z, the time mean of 1 - alpha.air (row mean
  over the 140 equal cells) over the written times t >= avg-start, with
  phi_se (batch means over the written times).
- stats.json: holdup, dp and outlet flux, each {mean, se, n} as cfddem's
  riser report computes them (batch means over 10 batches of the window;
  the flux mean from the cumulative outlet mass over the window and its se
  over 20 sub-windows).
"""
import argparse
import datetime
import json
import math
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import foamio  # noqa: E402

RHO_GAS = 1.2
RHO_P = 2500.0
EXTENT = (0.07, 0.006, 0.4)
NX, NY, NZ = 28, 5, 160
BATCHES = 10


def mean_se(v):
    n = len(v)
    if n == 0:
        return {"mean": float("nan"), "se": float("nan"), "n": 0}
    m = sum(v) / n
    if n < 2:
        return {"mean": m, "se": float("nan"), "n": n}
    var = sum((x - m) ** 2 for x in v) / (n - 1)
    return {"mean": m, "se": math.sqrt(var / n), "n": n}


def batch_means(v, nb=BATCHES):
    """Mean of all samples; se over nb contiguous equal batches (the last
    nb*m samples, m = len // nb; fewer samples than nb: each is a batch)."""
    if not v:
        return mean_se(v)
    m = len(v) // nb
    if m == 0:
        nb, m = len(v), 1
    tail = v[len(v) - nb * m:]
    b = [sum(tail[i * m:(i + 1) * m]) / m for i in range(nb)]
    out = mean_se(b)
    out["mean"] = sum(v) / len(v)
    return out


def parse_log(path):
    """Per step: t, parcels, mass in system, mass introduced, outlet escape
    mass, subcycles, ExecutionTime."""
    rows, cur, in_outlet = [], None, False
    offset = last_exec = 0.0
    with open(path) as f:
        for line in f:
            s = line.strip()
            m = re.match(r"^Time = (\S+)$", s)
            if m:
                tm = float(m.group(1))
                # A continued run restarts at its latest time folder: the
                # steps an interrupted run logged past it are superseded.
                while rows and rows[-1]["t"] >= tm - 1e-12:
                    rows.pop()
                cur = {"t": tm, "sub": 1, "out": 0.0, "n": 0, "m": 0.0, "in": 0.0}
                rows.append(cur)
                continue
            if cur is None:
                continue
            if s.endswith("move-collide subCycles"):
                cur["sub"] = int(s.split()[0])
            elif s.startswith("Current number of parcels"):
                cur["n"] = int(s.split("=")[1])
            elif s.startswith("Current mass in system"):
                cur["m"] = float(s.split("=")[1])
            elif s.startswith("- mass introduced"):
                # Summed over the injectors (run.sh's log filter already
                # folds make_feed.py's batches into one line).
                cur["in"] += float(s.split("=")[1])
            elif s.startswith("Parcel fate: patch"):
                in_outlet = s.startswith("Parcel fate: patch outlet ")
            elif s.startswith("- escape") and in_outlet:
                cur["out"] = float(s.split("=")[1].split(",")[1])
                in_outlet = False
            elif s.startswith("ExecutionTime"):
                # A continued run (run.sh RESUME=1) appends a log whose
                # count starts again at zero: carry the earlier total on.
                e = float(s.split()[2])
                if e + offset < last_exec:
                    offset = last_exec
                cur["exec"] = e + offset
                last_exec = cur["exec"]
                cur = None
    return [r for r in rows if "exec" in r]


def row_pressure(run, name):
    """A volFieldValue function object's p by time. A run continued
    (RESUME=1) writes a folder per start time; they are read in start order
    and a later folder's value replaces an earlier one's at the same time
    (the steps of a stopped continuation that the next one redid)."""
    base = os.path.join(run, "postProcessing", name)
    starts = sorted(os.listdir(base), key=float)
    p = {}
    for s in starts:
        p.update({round(r[0], 9): r[1] for r in foamio.read_dat(os.path.join(base, s, "volFieldValue.dat"))})
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--avg-start", type=float, required=True)
    ap.add_argument("--end", type=float, default=None,
                    help="ignore the steps and written times after this time (s): the state of a run since continued")
    ap.add_argument("--version", default="")
    ap.add_argument("--commands", nargs="*", default=[])
    a = ap.parse_args()
    run, out = a.run, a.out
    vol = EXTENT[0] * EXTENT[1] * EXTENT[2]
    area = EXTENT[0] * EXTENT[1]

    end = math.inf if a.end is None else a.end * (1 + 1e-12)
    all_steps = parse_log(os.path.join(run, "log.DPMFoam"))
    steps = [r for r in all_steps if r["t"] <= end]
    cut = len(steps) < len(all_steps)
    pb, pt = row_pressure(run, "pRowBottom"), row_pressure(run, "pRowTop")
    series = []
    for r in steps:
        k = round(r["t"], 9)
        dp = RHO_GAS * (pb[k] - pt[k]) if k in pb and k in pt else float("nan")
        series.append({"time": r["t"], "holdup": r["m"] / RHO_P / vol, "particles": r["n"],
                       "solids_in": r["in"], "solids_out": r["out"], "dp_Pa": dp,
                       "subcycles": r["sub"], "exec_s": r["exec"]})
    with open(os.path.join(out, "series.csv"), "w") as f:
        keys = list(series[0].keys())
        f.write(",".join(keys) + "\n")
        for r in series:
            f.write(",".join(repr(r[k]) for k in keys) + "\n")

    win = [r for r in series if r["time"] >= a.avg_start * (1 - 1e-12)]
    holdup = batch_means([r["holdup"] for r in win])
    dp = batch_means([r["dp_Pa"] for r in win if not math.isnan(r["dp_Pa"])])
    nw = 2 * BATCHES
    fluxes = []
    if len(win) > nw:
        m = len(win) // nw
        for b in range(nw):
            s0, s1 = win[b * m], win[(b + 1) * m - 1]
            fluxes.append((s1["solids_out"] - s0["solids_out"]) / ((s1["time"] - s0["time"]) * area))
    flux = mean_se(fluxes)
    if len(win) > 1:
        flux["mean"] = (win[-1]["solids_out"] - win[0]["solids_out"]) / ((win[-1]["time"] - win[0]["time"]) * area)

    # Profiles from the written alpha.air.
    ncell = NX * NY * NZ
    cc = foamio.read_internal_field(os.path.join(run, "0", "C"), ncell)
    rowk = [min(NZ - 1, int(c[2] / (EXTENT[2] / NZ))) for c in cc]
    times = [(v, n) for v, n in foamio.time_dirs(run)
             if a.avg_start * (1 - 1e-12) <= v <= end and os.path.exists(os.path.join(run, n, "alpha.air"))]
    per_time = []
    for v, n in times:
        al = foamio.read_internal_field(os.path.join(run, n, "alpha.air"), ncell)
        s = [0.0] * NZ
        for i, x in enumerate(al):
            s[rowk[i]] += 1.0 - x
        per_time.append([x / (NX * NY) for x in s])
    dz = EXTENT[2] / NZ
    prof = []
    for k in range(NZ):
        st = batch_means([pt_[k] for pt_ in per_time])
        prof.append((dz * (k + 0.5), st["mean"], st["se"], st["n"]))
    with open(os.path.join(out, "profiles.csv"), "w") as f:
        f.write("z,phi,phi_se,batches\n")
        for z, ph, se, n in prof:
            f.write("%r,%r,%r,%d\n" % (z, ph, se, n))

    wall = None
    wp = os.path.join(run, "wall_seconds.txt")
    # The wall time is the whole run's: unknown for a cut (--end) before its end.
    if os.path.exists(wp) and not cut:
        wall = float(open(wp).read().split()[0])
    subs = [r["subcycles"] for r in series]
    stats = {
        "avg_start": a.avg_start, "end": series[-1]["time"], "steps": len(series),
        "samples_in_window": len(win), "written_times_in_window": [v for v, _ in times],
        "holdup": holdup, "dp_Pa": dp, "outlet_flux_kg_m2s": flux,
        "inlet_flux_kg_m2s": (series[-1]["solids_in"] - series[0]["solids_in"]) / ((series[-1]["time"] - series[0]["time"]) * area),
        "particles_end": series[-1]["particles"],
        "subcycles": {"min": min(subs), "max": max(subs), "mean": sum(subs) / len(subs)},
        "dem_dt_mean_s": sum(5e-5 / s for s in subs) / len(subs),
        "cpu_seconds": series[-1]["exec_s"], "wall_seconds": wall,
        "units": "holdup: solids volume / domain volume; dp_Pa: Pa (kinematic p x 1.2); flux: kg/(m2 s) over the 0.07 x 0.006 m cross-section",
    }
    cm = os.path.join(run, "contact_mapping.json")
    if os.path.exists(cm):
        stats["contact_mapping"] = json.load(open(cm))
    with open(os.path.join(out, "stats.json"), "w") as f:
        json.dump(stats, f, indent=1)
    log = os.path.join(run, "log.DPMFoam")
    meta = {
        "case": "riser_small_dpm", "openfoam": a.version, "build": foamio.build_line(log),
        "solver": "DPMFoam (serial)", "run_started": foamio.run_start(log),
        "commands": a.commands, "run_folder": "reference/openfoam/_work/riser_small_dpm (not committed)",
        "extracted_utc": datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
        "extraction": "python3 reference/openfoam/riser_small_dpm/extract_dpm.py (standard library): series from log.DPMFoam cloud info and the pRowBottom/pRowTop volFieldValue function objects; profiles from alpha.air at the written times >= avg_start",
        "cpu_seconds": series[-1]["exec_s"], "wall_seconds": wall,
    }
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    print(json.dumps({k: stats[k] for k in ("holdup", "dp_Pa", "outlet_flux_kg_m2s", "subcycles", "cpu_seconds", "wall_seconds")}, indent=1))


if __name__ == "__main__":
    main()
