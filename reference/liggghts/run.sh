#!/usr/bin/env bash
# Reruns every LIGGGHTS/LAMMPS reference case and re-extracts every CSV.
#   ./run.sh                 all cases (collisions take ~1 min, packing ~15-30 min)
#   ./run.sh head_on wall_normal oblique packing   a subset
#   PACK_STEPS=120000 ./run.sh packing             packing run length (dt = 5e-6 s)
# Extraction uses python3 (standard library only). Each case writes meta.json.
set -euo pipefail
cd "$(dirname "$0")"

if ! command -v liggghts >/dev/null 2>&1 || ! command -v lmp >/dev/null 2>&1; then
  apt-get update && apt-get install -y liggghts lammps
fi
command -v python3 >/dev/null || { echo "run.sh: python3 is required" >&2; exit 1; }

cases=("$@")
[ ${#cases[@]} -eq 0 ] && cases=(head_on wall_normal oblique packing)

for c in "${cases[@]}"; do
  case "$c" in
    head_on)     python3 tools/collide.py head_on ;;
    wall_normal) python3 tools/collide.py wall_normal ;;
    oblique)     python3 tools/collide.py oblique && python3 tools/collide.py oblique_lammps ;;
    packing)     python3 tools/packing.py run --steps "${PACK_STEPS:-120000}" ;;
    *) echo "run.sh: unknown case $c" >&2; exit 2 ;;
  esac
  echo "run.sh: $c done"
done
