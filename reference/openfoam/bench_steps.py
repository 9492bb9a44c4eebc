#!/usr/bin/env python3
"""Seconds per step and pressure iterations from an OpenFOAM solver log.

usage: bench_steps.py LOG SKIP  -> prints 'exec_s_per_step clock_s_per_step p_iters_per_step n'
The first SKIP steps (start-up) are left out of the averages.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import foamio  # noqa: E402

steps = foamio.parse_solver_log(sys.argv[1])
skip = int(sys.argv[2])
if len(steps) <= skip + 1:
    print("nan nan nan 0")
    sys.exit(0)
a, b = steps[skip - 1] if skip > 0 else {"exec": 0.0, "clock": 0.0}, steps[-1]
n = len(steps) - skip
its = [sum(s[2] for s in st["solves"] if s[1] == "p") for st in steps[skip:]]
print("%.6f %.6f %.2f %d" % ((b["exec"] - a["exec"]) / n, (b["clock"] - a["clock"]) / n,
                             sum(its) / len(its), n))
