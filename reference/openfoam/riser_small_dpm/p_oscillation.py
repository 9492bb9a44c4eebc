"""Odd-even oscillation of DPMFoam's row-mean pressures in the averaging
window (python3 standard library): half-amplitude (mean |p_i - p_(i-1)|/2),
the raw standard deviation and that of the means of consecutive step pairs,
in Pa (kinematic p x 1.2).

  python3 p_oscillation.py RUN_DIR [AVG_START]
"""
import os
import statistics
import sys

run = sys.argv[1]
t0 = float(sys.argv[2]) if len(sys.argv) > 2 else 0.06
for name in ("pRowBottom", "pRowTop"):
    rows = []
    with open(os.path.join(run, "postProcessing", name, "0", "volFieldValue.dat")) as f:
        for line in f:
            if not line.startswith("#") and line.strip():
                t, p = map(float, line.split()[:2])
                if t >= t0:
                    rows.append(1.2 * p)
    half = sum(abs(rows[i] - rows[i - 1]) for i in range(1, len(rows))) / (len(rows) - 1) / 2
    pairs = [(rows[i] + rows[i + 1]) / 2 for i in range(0, len(rows) - 1, 2)]
    print("%s half_amplitude_Pa=%.1f std_raw_Pa=%.1f std_pair_means_Pa=%.1f steps=%d"
          % (name, half, statistics.pstdev(rows), statistics.pstdev(pairs), len(rows)))
