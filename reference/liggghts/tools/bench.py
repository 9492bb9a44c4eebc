#!/usr/bin/env python3
"""Timing of LIGGGHTS 3.8.0, LAMMPS (gran/hooke/history) and cfddem on the bench cases.
Called by bench.sh (see there for the environment variables). Python standard library only.
"""
import csv
import datetime
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bed_input  # noqa: E402
from collide import tool_version  # noqa: E402

ROOT = os.path.dirname(HERE)                 # reference/liggghts
REPO = os.path.dirname(os.path.dirname(ROOT))
BENCH = os.path.join(ROOT, "bench")
RUNS = os.path.join(BENCH, "runs")
MAKE_INIT = os.path.join(HERE, "make_init.py")
CASES = ["dense_20k", "dense_80k", "dilute_20k", "dilute_80k"]
NPART = {"dense_20k": 20000, "dense_80k": 80000, "dilute_20k": 20000, "dilute_80k": 80000}


def sh(cmd, cwd=None, log=None):
    print("+ " + " ".join(cmd), flush=True)
    if log:
        with open(log, "w") as f:
            subprocess.run(cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL, check=True)
    else:
        subprocess.run(cmd, cwd=cwd, stdin=subprocess.DEVNULL, check=True)


def mpirun(np_, bind=True):
    """The mpirun prefix; `bind=False` turns off mpirun's own core binding
    (for a rank pinned by taskset)."""
    return ["mpirun", "--allow-run-as-root", "-np", str(np_)] + ([] if bind else ["--bind-to", "none"])


def loop_time(logfile):
    t = None
    with open(logfile) as f:
        for line in f:
            m = re.match(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", line)
            if m and int(m.group(3)) > 0:
                t = (float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4)))
    return t


def ensure_states():
    """Create the initial states under bench/ if missing (cached). A dense case
    whose .csv is there but whose .data is not gets the .data rebuilt from the
    .csv (same positions, same box); the dilute cases are regenerated from their
    seed (byte-identical)."""
    def have(prefix):
        return os.path.exists(prefix + ".data") and os.path.exists(prefix + ".csv")

    def data_from_csv(prefix):
        tmp = tempfile.mkdtemp(prefix="bench_state_")
        sh([sys.executable, MAKE_INIT, "csv", "--csv", prefix + ".csv", "--out", os.path.join(tmp, "s")])
        shutil.move(os.path.join(tmp, "s.data"), prefix + ".data")
        shutil.rmtree(tmp, ignore_errors=True)

    for case in ("dense_20k", "dense_80k"):
        p = os.path.join(BENCH, case)
        if not os.path.exists(p + ".data") and os.path.exists(p + ".csv"):
            data_from_csv(p)
    p = os.path.join(BENCH, "dense_20k")
    if not have(p):
        src = os.path.join(ROOT, "packing", "packing_final.csv")
        if not os.path.exists(src):
            sys.exit("bench: %s missing: run ./run.sh (packing case) first" % src)
        sh([sys.executable, MAKE_INIT, "csv", "--csv", src, "--out", p])
    p = os.path.join(BENCH, "dense_80k")
    if not have(p):
        settle_80k(p)
    for case, n in (("dilute_20k", 20000), ("dilute_80k", 80000)):
        p = os.path.join(BENCH, case)
        if not have(p):
            sh([sys.executable, MAKE_INIT, "random", "--n", str(n), "--phi", "0.03", "--vz0", "5",
                "--out", p])


def settle_80k(prefix):
    """80k dense bed: 4 stacked copies of the settled 20k bed, settled once more
    with LIGGGHTS (gravity, walls, same contact law), cached as bench/dense_80k.*"""
    steps = int(os.environ.get("SETTLE80_STEPS", "10000"))
    np_ = int(os.environ.get("SETTLE80_NP", "2"))
    d = os.path.join(BENCH, "settle_80k")
    os.makedirs(d, exist_ok=True)
    src = os.path.join(ROOT, "packing", "packing_final.csv")
    sh([sys.executable, MAKE_INIT, "stack", "--csv", src, "--copies", "4",
        "--out", os.path.join(d, "stacked")])
    deck = bed_input.liggghts("stacked.data", steps, 1000, "final_dump.txt", np_,
                              boxfile=os.path.join(d, "stacked.data"))
    with open(os.path.join(d, "in.liggghts"), "w") as f:
        f.write(deck)
    sh(["nice", "-n", "10"] + mpirun(np_) + ["liggghts", "-in", "in.liggghts", "-log", "log.liggghts"],
       cwd=d, log=os.path.join(d, "screen.txt"))
    import packing  # noqa: E402
    atoms = packing.read_dump(os.path.join(d, "final_dump.txt"))
    packing.write_bed_csv(os.path.join(d, "settled.csv"), atoms)
    rows, _ = packing.parse_thermo(os.path.join(d, "log.liggghts"))
    st = packing.bed_stats(atoms)
    st.update(settle_steps=steps, settle_time_s=steps * bed_input.DT, final_ke_J=rows[-1][3],
              source="4 stacked copies of packing/packing_final.csv (make_init.py stack)")
    with open(os.path.join(d, "settle_stats.json"), "w") as f:
        json.dump(st, f, indent=2)
        f.write("\n")
    sh([sys.executable, MAKE_INIT, "csv", "--csv", os.path.join(d, "settled.csv"), "--out", prefix])


def run_peer(tool, case, np_, steps, pin=None):
    d = os.path.join(RUNS, "%s_%s_np%d" % (case, tool, np_))
    os.makedirs(d, exist_ok=True)
    data = os.path.join(BENCH, case + ".data")
    f = bed_input.liggghts if tool == "liggghts" else bed_input.lammps
    with open(os.path.join(d, "in.txt"), "w") as fh:
        fh.write(f(data, steps, max(steps // 10, 1), None, np_))
    exe = "liggghts" if tool == "liggghts" else "lmp"
    cmd = mpirun(np_, bind=pin is None) + [exe, "-in", "in.txt", "-log", "log.txt"]
    if pin is not None:
        cmd = ["taskset", "-c", str(pin)] + cmd
    sh(cmd, cwd=d, log=os.path.join(d, "screen.txt"))
    lt = loop_time(os.path.join(d, "log.txt"))
    t, procs, nst, nat = lt
    return dict(loop_time_s=t, procs=procs, steps=nst, atoms=nat, rate=nat * nst / t,
                loadavg_1min_after=os.getloadavg()[0])


def run_cfddem(case, threads, pin=None):
    toml = os.path.join(ROOT, "bench", case + ".toml")
    if not os.path.exists(toml):
        print("bench: %s missing: skipping cfddem for %s" % (os.path.relpath(toml, REPO), case), flush=True)
        return None
    exe = os.path.join(REPO, "target", "release", "cfddem")
    if not os.path.exists(exe):
        print("bench: cfddem binary missing: skipping cfddem for %s" % case, flush=True)
        return None
    out = tempfile.mkdtemp(prefix="cfddem_bench_%s_t%d_" % (case, threads))
    try:
        cmd = [exe, "run", os.path.relpath(toml, REPO), "--threads", str(threads), "--out", out]
        if pin is not None:
            cmd = ["taskset", "-c", str(pin)] + cmd
        sh(cmd, cwd=REPO,
           log=os.path.join(RUNS, "%s_cfddem_t%d.txt" % (case, threads)))
        with open(os.path.join(out, "summary.json")) as f:
            return dict(rate=float(json.load(f)["particle_steps_per_second"]),
                        loadavg_1min_after=os.getloadavg()[0])
    except (subprocess.CalledProcessError, KeyError, OSError, ValueError) as e:
        print("bench: cfddem failed for %s threads=%d: %s" % (case, threads, e), flush=True)
        return None
    finally:
        shutil.rmtree(out, ignore_errors=True)


def simultaneous(cases, peers, steps, reps):
    """cfddem (1 thread, CPU 0) and a peer (1 rank, CPU 1) at the same time, so
    that both see the same drift of a shared host; `reps` pairs per case and
    peer, ratios per pair and their median."""
    from concurrent.futures import ThreadPoolExecutor
    out = []
    for case in cases:
        for peer in peers:
            ratios = []
            for rep in range(reps):
                with ThreadPoolExecutor(2) as ex:
                    fc = ex.submit(run_cfddem, case, 1, 0)
                    fp = ex.submit(run_peer, peer, case, 1, steps, 1)
                    c, p = fc.result(), fp.result()
                if not c:
                    break
                ratios.append(c["rate"] / p["rate"])
                print("SIMULTANEOUS case=%s peer=%s rep=%d cfddem=%.6g peer_rate=%.6g ratio=%.4g"
                      % (case, peer, rep + 1, c["rate"], p["rate"], ratios[-1]), flush=True)
            if ratios:
                med = sorted(ratios)[len(ratios) // 2]
                out.append(dict(case=case, peer=peer, ratios=ratios, median=med))
                print("RATIO_SIMULTANEOUS case=%s threads=1 peer=%s median_speedup=%.4g pairs=%d"
                      % (case, peer, med, len(ratios)), flush=True)
    with open(os.path.join(BENCH, "results_simultaneous.json"), "w") as f:
        json.dump({"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                   "steps": steps, "results": out}, f, indent=2)
        f.write("\n")


def main():
    steps = int(os.environ.get("BENCH_STEPS", "2000"))
    cases = os.environ.get("BENCH_CASES", " ".join(CASES)).split()
    nps = [int(x) for x in os.environ.get("BENCH_NP", "1 2").split()]
    peers = os.environ.get("BENCH_PEERS", "liggghts lammps").split()
    os.makedirs(RUNS, exist_ok=True)
    ensure_states()
    if os.environ.get("BENCH_SIMULTANEOUS") == "1":
        simultaneous(cases, peers, steps, int(os.environ.get("BENCH_REPS", "3")))
        return
    if os.getloadavg()[0] > 0.5:
        print("bench: note: 1-min load average is %.2f before the timings (machine has %d CPUs): "
              "other jobs will distort the numbers" % (os.getloadavg()[0], os.cpu_count()), flush=True)
    results = []
    for case in cases:
        for np_ in nps:
            row = dict(case=case, threads=np_, steps=steps, n=NPART[case])
            for peer in peers:
                r = run_peer(peer, case, np_, steps)
                row[peer] = r
                print("RESULT case=%s tool=%s np=%d loop_time_s=%.4g particle_steps_per_s=%.6g loadavg=%.2f"
                      % (case, peer, np_, r["loop_time_s"], r["rate"], r["loadavg_1min_after"]), flush=True)
            c = run_cfddem(case, np_)
            row["cfddem"] = c
            if c:
                print("RESULT case=%s tool=cfddem threads=%d particle_steps_per_s=%.6g"
                      % (case, np_, c["rate"]), flush=True)
            results.append(row)
    with open(os.path.join(BENCH, "results.json"), "w") as f:
        json.dump({"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                   "liggghts_version": tool_version("liggghts"), "lammps_version": tool_version("lmp"),
                   "nproc_machine": os.cpu_count(), "results": results}, f, indent=2)
        f.write("\n")
    with open(os.path.join(BENCH, "results.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["case", "threads", "steps", "particles", "tool", "particle_steps_per_s"])
        for row in results:
            for tool in peers + ["cfddem"]:
                if row.get(tool):
                    w.writerow([row["case"], row["threads"], steps if tool != "cfddem" else "toml",
                                row["n"], tool, "%.6g" % row[tool]["rate"]])
    for row in results:
        for peer in peers:
            c, p = row.get("cfddem"), row[peer]
            sp = ("%.4g" % (c["rate"] / p["rate"])) if c else "NA"
            print("RATIO case=%s threads=%d peer=%s speedup=%s" % (row["case"], row["threads"], peer, sp))


if __name__ == "__main__":
    main()
