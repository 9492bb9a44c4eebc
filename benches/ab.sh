#!/usr/bin/env bash
# Side-by-side timing of two builds, alternating runs, on the same machine:
#
#   benches/ab.sh BASE_REV            # e.g. benches/ab.sh c3c40a6
#   REPS=3 THREADS=1 benches/ab.sh BASE_REV
#
# Builds BASE_REV (in a temporary git worktree) and the working tree, then
# alternates, REPS times each:
#   - the coupling bench (`benches/coupling_step.rs`): criterion medians of
#     map+forces and of a whole coupled step, and the coupling's, DEM's and
#     gas's shares of the coupled steps (from the bench's stage timers);
#   - a 0.01 s run of the reduced riser (verification/riser/small_U5.95_kr100.toml,
#     shortened), wall and user seconds.
# Timings on a shared machine drift: compare the two builds only within one
# run of this script.
#
#   SIMULTANEOUS=1 benches/ab.sh BASE_REV
#
# runs the two builds at the same time instead, one thread each, pinned to
# cores 0 and 1 (swapped every repetition), so that both see the same drift
# of the host: on this 2-vCPU machine consecutive runs of one build differed
# by up to 25 %, the two halves of a simultaneous pair by a few per cent.
set -euo pipefail
BASE=${1:?usage: benches/ab.sh BASE_REV}
REPS=${REPS:-2}
THREADS=${THREADS:-2}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d /tmp/cfddem-ab.XXXXXX)
trap 'git -C "$ROOT" worktree remove --force "$WORK/base" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT

. "$ROOT/benches/ab_base.sh"
ab_base_worktree "$ROOT" "$WORK" "$BASE"
build() { # dir target -> prints the bench binary
    (cd "$1" && CARGO_TARGET_DIR="$2" cargo build --release --bin cfddem -q \
        && CARGO_TARGET_DIR="$2" cargo bench --bench coupling_step --no-run 2>&1 \
        | grep -o '(.*coupling_step-[0-9a-f]*)' | tr -d '()')
}
A=$(build "$WORK/base" "$ROOT/target/ab-base")
B=$(build "$ROOT" "$ROOT/target")
[ "${A:0:1}" = / ] || A="$WORK/base/$A"
[ "${B:0:1}" = / ] || B="$ROOT/$B"
sed 's/^duration = .*/duration = 0.01/' "$ROOT/verification/riser/small_U5.95_kr100.toml" > "$WORK/riser.toml"
if [ "${SIMULTANEOUS:-0}" = 1 ]; then THREADS=1; fi
echo "base $BASE against the working tree, $THREADS thread(s), load $(cut -d' ' -f1-3 /proc/loadavg)"
one() { # which core -> the bench's and the riser's lines
    local which=$1 core=$2 X=$A EXE=$ROOT/target/ab-base/release/cfddem
    if [ "$which" = new ]; then X=$B; EXE=$ROOT/target/release/cfddem; fi
    local out m s st t
    out=$(cd "$WORK" && RAYON_NUM_THREADS=1 taskset -c "$core" "$X" --bench 2>&1)
    m=$(echo "$out" | grep -A1 "map_and_forces$" | grep time: | awk '{print $4}')
    s=$(echo "$out" | grep -A1 "coupled_step_with_10_dem_substeps$" | grep time: | awk '{print $4}')
    st=$(echo "$out" | grep '^stage' | awk '{v[$2]=$3; t+=$3} END {c=v["coupling_map:"]+v["coupling_forces:"]; d=v["integration:"]+v["neighbour:"]+v["contacts:"]; printf "share_coupling=%.1f%% share_dem=%.1f%% share_gas=%.1f%% coupling/dem=%.2f", 100*c/t, 100*d/t, 100*v["gas:"]/t, c/d}')
    echo "coupling_bench $which core=$core map_and_forces_ms=$m coupled_step_ms=$s $st"
    rm -rf "$WORK/out-$which"
    t=$( { /usr/bin/time -f "wall_s=%e user_s=%U" taskset -c "$core" "$EXE" run "$WORK/riser.toml" --threads 1 --quiet --out "$WORK/out-$which" >/dev/null; } 2>&1 | tail -1)
    echo "reduced_riser_0.01s $which core=$core $t"
}
if [ "${SIMULTANEOUS:-0}" = 1 ]; then
    echo "(simultaneous: one thread each, pinned)"
    for r in $(seq "$REPS"); do
        c=$(( (r + 1) % 2 ))
        one base $c > "$WORK/a.txt" &
        one new $((1 - c)) > "$WORK/b.txt"
        wait
        cat "$WORK/a.txt" "$WORK/b.txt"
    done
    exit 0
fi
for r in $(seq "$REPS"); do
    for which in base new; do
        X=$A; EXE=$ROOT/target/ab-base/release/cfddem
        if [ $which = new ]; then X=$B; EXE=$ROOT/target/release/cfddem; fi
        out=$(cd "$WORK" && RAYON_NUM_THREADS=$THREADS "$X" --bench 2>&1)
        m=$(echo "$out" | grep -A1 "map_and_forces$" | grep time: | awk '{print $4}')
        s=$(echo "$out" | grep -A1 "coupled_step_with_10_dem_substeps$" | grep time: | awk '{print $4}')
        st=$(echo "$out" | grep '^stage' | awk '{v[$2]=$3; t+=$3} END {c=v["coupling_map:"]+v["coupling_forces:"]; d=v["integration:"]+v["neighbour:"]+v["contacts:"]; printf "share_coupling=%.1f%% share_dem=%.1f%% share_gas=%.1f%% coupling/dem=%.2f", 100*c/t, 100*d/t, 100*v["gas:"]/t, c/d}')
        echo "coupling_bench $which map_and_forces_ms=$m coupled_step_ms=$s $st"
        rm -rf "$WORK/out"
        t=$( { /usr/bin/time -f "wall_s=%e user_s=%U" "$EXE" run "$WORK/riser.toml" --threads "$THREADS" --quiet --out "$WORK/out" >/dev/null; } 2>&1 | tail -1)
        echo "reduced_riser_0.01s $which $t"
    done
done
