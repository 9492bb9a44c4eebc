#!/usr/bin/env bash
# Timing of LIGGGHTS 3.8.0, LAMMPS (gran/hooke/history) and cfddem on
# dense_20k, dense_80k, dilute_20k, dilute_80k, on 1 and 2 MPI ranks / threads.
# Environment (all optional):
#   BENCH_STEPS=2000            steps per timed run (dt = 5e-6 s)
#   BENCH_CASES="dense_20k dense_80k dilute_20k dilute_80k"
#   BENCH_NP="1 2"              MPI ranks (LIGGGHTS, LAMMPS) = --threads (cfddem)
#   BENCH_PEERS="liggghts lammps"
#   SETTLE80_STEPS=10000 SETTLE80_NP=2   one-off settling of the 80k bed (cached in bench/)
#   BENCH_SIMULTANEOUS=1 BENCH_REPS=3    instead: cfddem (1 thread) and each peer (1 rank)
#                               at the same time on the two CPUs, REPS pairs, median ratio
#                               (RATIO_SIMULTANEOUS lines, bench/results_simultaneous.json)
# Output: RESULT lines, bench/results.{json,csv}, and at the end one line per
# case, thread count and peer:
#   RATIO case=<name> threads=<n> peer=<liggghts|lammps> speedup=<cfddem rate / peer rate>
set -euo pipefail
cd "$(dirname "$0")"
REPO="$(cd ../.. && pwd)"

if ! command -v liggghts >/dev/null 2>&1 || ! command -v lmp >/dev/null 2>&1; then
  apt-get update && apt-get install -y liggghts lammps
fi
command -v mpirun >/dev/null || { echo "bench.sh: mpirun missing (apt-get install openmpi-bin)" >&2; exit 1; }

# cfddem binary: build it if missing and at least one case file exists
if [ ! -x "$REPO/target/release/cfddem" ] && ls bench/*.toml >/dev/null 2>&1; then
  echo "bench.sh: building cfddem (cargo build --release)"
  (cd "$REPO" && cargo build --release) || echo "bench.sh: cargo build failed; cfddem will be skipped"
fi

exec python3 tools/bench.py
