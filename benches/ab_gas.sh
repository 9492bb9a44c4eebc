#!/usr/bin/env bash
# Side-by-side timing of the gas solver of two builds on the empty riser of
# reference/openfoam/bench (28 x 5 x 628 cells, dt = 5e-5 s, 100 steps from
# rest), alternating runs at 1 and 2 threads:
#
#   benches/ab_gas.sh BASE_REV            # e.g. benches/ab_gas.sh c705e6c
#   REPS=5 benches/ab_gas.sh BASE_REV
#   CASE=riser_small benches/ab_gas.sh BASE_REV
#
# CASE=riser_small times the whole run of the built-in default case
# (cases/riser_small.toml, 0.01 s: 200 gas steps, 2,000 DEM steps, with its
# analyses and output) instead: the summary's wall seconds, not the gas
# step alone.
#
# Builds BASE_REV (in a temporary git worktree, target/ab-base) and the
# working tree, then per repetition and thread count runs base then new
# back to back and prints both seconds per gas step and their ratio; ends
# with the median ratio per thread count:
#
#   AB case=empty_riser threads=<n> speedup=<median of base s/step / new s/step>
#
# Only the ratios of neighbouring runs mean much on a shared machine (the
# host's speed drifts by tens of per cent over minutes).
set -euo pipefail
BASE=${1:?usage: benches/ab_gas.sh BASE_REV}
REPS=${REPS:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d /tmp/cfddem-abgas.XXXXXX)
trap 'git -C "$ROOT" worktree remove --force "$WORK/base" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT

. "$ROOT/benches/ab_base.sh"
ab_base_worktree "$ROOT" "$WORK" "$BASE"
(cd "$WORK/base" && CARGO_TARGET_DIR="$ROOT/target/ab-base" cargo build --release --bin cfddem -q)
(cd "$ROOT" && cargo build --release --bin cfddem -q)
A="$ROOT/target/ab-base/release/cfddem"
B="$ROOT/target/release/cfddem"
CASE=${CASE:-empty_riser}
case "$CASE" in
    empty_riser)
        sed 's/^duration = .*/duration = 0.005        # s: 100 gas steps/' \
            "$ROOT/reference/openfoam/bench/empty_riser.toml" > "$WORK/case.toml"
        KEY=seconds_per_gas_step ;;
    riser_small)
        sed 's/^duration = .*/duration = 0.01/' "$ROOT/cases/riser_small.toml" > "$WORK/case.toml"
        KEY=wall_seconds ;;
    *) echo "CASE must be empty_riser or riser_small" >&2; exit 2 ;;
esac

step_time() { # binary threads -> seconds per gas step (empty_riser) or of the run (riser_small)
    "$1" run "$WORK/case.toml" --out "$WORK/out" --threads "$2" > /dev/null 2>&1
    python3 -c "import json; print(json.load(open('$WORK/out/summary.json'))['$KEY'])"
}

echo "load before: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores; base $BASE, new = working tree"
declare -A RATIOS
for r in $(seq "$REPS"); do
    for t in 1 2; do
        a=$(step_time "$A" "$t")
        b=$(step_time "$B" "$t")
        ratio=$(python3 -c "print(round($a / $b, 3))")
        RATIOS[$t]="${RATIOS[$t]:-} $ratio"
        echo "rep=$r threads=$t base_s=$a new_s=$b ratio=$ratio ($KEY)"
    done
done
for t in 1 2; do
    med=$(python3 -c "import statistics, sys; print(statistics.median(float(x) for x in sys.argv[1:]))" ${RATIOS[$t]})
    echo "AB case=$CASE threads=$t speedup=$med"
done
