#!/usr/bin/env bash
# Simultaneous one-thread timing of two builds on the DEM bench cases of
# reference/liggghts/bench:
#
#   benches/ab_dem.sh BASE_REV [CASE ...]      # default: dense_20k dilute_20k
#   REPS=5 benches/ab_dem.sh BASE_REV dense_80k
#   BASE_RUSTFLAGS="" benches/ab_dem.sh f9125e4 # base as a generic build
#
# Builds BASE_REV (temporary git worktree, target/ab-base; with the working
# tree's compiler flags unless BASE_RUSTFLAGS is set, which then become the
# base build's RUSTFLAGS) and the working tree, then per case and
# repetition runs both at the same time, `cfddem run <case>.toml --threads 1`,
# pinned to CPUs 0 and 1 (swapped every repetition), so that both see the
# same drift of the host. Prints per pair both rates (particle-steps/s, from
# the summaries), their ratio and whether the two series.csv are the same
# bytes (same_series=yes: the change kept the bits), and per case
#
#   AB case=<name> threads=1 speedup=<median of new rate / base rate>
#
# The case inputs come from bench.sh (dense_80k) or, for the 20k cases, from
#   python3 reference/liggghts/tools/make_init.py csv --csv reference/liggghts/packing/packing_final.csv --out reference/liggghts/bench/dense_20k
#   python3 reference/liggghts/tools/make_init.py random --n 20000 --phi 0.03 --vz0 5 --out reference/liggghts/bench/dilute_20k
set -euo pipefail
BASE=${1:?usage: benches/ab_dem.sh BASE_REV [CASE ...]}
shift
CASES=${*:-dense_20k dilute_20k}
REPS=${REPS:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BENCH="$ROOT/reference/liggghts/bench"
WORK=$(mktemp -d /tmp/cfddem-abdem.XXXXXX)
trap 'git -C "$ROOT" worktree remove --force "$WORK/base" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT

. "$ROOT/benches/ab_base.sh"
ab_base_worktree "$ROOT" "$WORK" "$BASE"
if [ -n "${BASE_RUSTFLAGS+set}" ]; then
    (cd "$WORK/base" && RUSTFLAGS="$BASE_RUSTFLAGS" CARGO_TARGET_DIR="$ROOT/target/ab-base" cargo build --release --bin cfddem -q)
else
    (cd "$WORK/base" && CARGO_TARGET_DIR="$ROOT/target/ab-base" cargo build --release --bin cfddem -q)
fi
(cd "$ROOT" && cargo build --release --bin cfddem -q)
A="$ROOT/target/ab-base/release/cfddem"
B="$ROOT/target/release/cfddem"

rate() { python3 -c "import json; print(json.load(open('$1/summary.json'))['particle_steps_per_second'])"; }

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores; base $BASE, new = working tree"
for case in $CASES; do
    [ -f "$BENCH/$case.toml" ] || { echo "ab_dem: $BENCH/$case.toml missing" >&2; exit 1; }
    ratios=""
    for r in $(seq "$REPS"); do
        ca=$(( r % 2 )); cb=$(( 1 - ca ))
        (cd "$BENCH" && taskset -c "$ca" "$A" run "$case.toml" --out "$WORK/a" --threads 1 > "$WORK/a.log" 2>&1) &
        (cd "$BENCH" && taskset -c "$cb" "$B" run "$case.toml" --out "$WORK/b" --threads 1 > "$WORK/b.log" 2>&1) &
        wait
        a=$(rate "$WORK/a"); b=$(rate "$WORK/b")
        same=$(cmp -s "$WORK/a/series.csv" "$WORK/b/series.csv" && echo yes || echo no)
        ratio=$(python3 -c "print(round($b / $a, 3))")
        ratios="$ratios $ratio"
        echo "case=$case rep=$r base=$a new=$b ratio=$ratio same_series=$same"
    done
    med=$(python3 -c "import statistics, sys; print(statistics.median(float(x) for x in sys.argv[1:]))" $ratios)
    echo "AB case=$case threads=1 speedup=$med"
done
