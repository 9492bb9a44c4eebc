#!/usr/bin/env bash
# Timing benchmark: the reduced riser with particles (riser_small_dpm: 28 x 5
# x 160 cells, gas dt 5e-5 s, DEM dt about 5e-6 s, 0.85 mm glass fed at
# 0.01344 kg/s) in OpenFOAM v1912 DPMFoam and in cfddem, on 1 and 2 cores,
# for the same simulated time from the same fresh (empty) start, or (FROM)
# from a riser already loaded with particles.
#
#   reference/openfoam/bench_riser.sh              # SIM_TIME=0.02 s from empty
#   SIM_TIME=0.05 reference/openfoam/bench_riser.sh
#   FROM=0.5 reference/openfoam/bench_riser.sh     # 0.02 s from t = 0.5 s
#   NO_BUILD=1 ...  do not run 'cargo build --release' if the binary is missing
#
# FROM=T: both codes continue their own run of the case at t = T s (about
# 16,700 particles per second fed and none out before 0.6 s, so T sets the
# load: some 8,000 particles at 0.5 s). DPMFoam starts from the time
# folder T of reference/openfoam/_work/riser_small_dpm (FROM_CASE to point
# elsewhere), which `END_TIME=0.6 reference/openfoam/riser_small_dpm/run.sh`
# writes (every 5 ms); cfddem runs the case to T first (not timed; 2
# threads), then `cfddem resume` runs the timed SIM_TIME from that
# checkpoint.
#
# Times are wall-clock seconds of the whole solver run (set-up included,
# mesh generation and decomposition excluded), measured with date; the load
# average is printed before and after each run. DPMFoam on 2 cores:
# decomposePar (simple, (1 1 2)) + mpirun -np 2 DPMFoam -parallel.
set -euo pipefail

HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
SIM_TIME=${SIM_TIME:-0.02}
FROM=${FROM:-}
FROM_CASE=${FROM_CASE:-$HERE/_work/riser_small_dpm}
CORES=(1 2)
NICE=${NICE:-nice -n 10}
CASE=$HERE/riser_small_dpm
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
BIN="$TARGET/release/cfddem"

if ! command -v DPMFoam >/dev/null 2>&1 || ! command -v blockMesh >/dev/null 2>&1; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y openfoam
fi
export WM_PROJECT_DIR=/usr/share/openfoam

TMP=$(mktemp -d /tmp/cfddem-bench-riser.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
now() { date +%s.%N; }
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
base="$TMP/base"
mkdir -p "$base"
if [ -z "$FROM" ]; then
    END=$SIM_TIME
    echo "bench: riser_small_dpm, $SIM_TIME s simulated from an empty riser, work folder $TMP"
    cp -r "$CASE/system" "$CASE/constant" "$base/"
    cp -r "$CASE/0.orig" "$base/0"
    ( cd "$base"
      python3 "$CASE/make_feed.py" . --patch > log.make_feed   # the reference's feed
      blockMesh > log.blockMesh 2>&1
      topoSet > log.topoSet 2>&1
      createPatch -overwrite > log.createPatch 2>&1 )
else
    END=$(python3 -c "print(round($FROM + $SIM_TIME, 9))")
    # OpenFOAM names the time folder by its shortest form (0.5, not 0.50).
    TDIR=$(python3 -c "print('%g' % $FROM)")
    if [ ! -d "$FROM_CASE/$TDIR/lagrangian" ] || [ ! -d "$FROM_CASE/constant/polyMesh" ]; then
        echo "bench_riser.sh: FROM=$FROM needs the DPMFoam state $FROM_CASE/$TDIR (with its lagrangian/ folder) and the mesh"
        echo "  in $FROM_CASE/constant/polyMesh: run END_TIME=<at least $FROM> reference/openfoam/riser_small_dpm/run.sh first"
        exit 2
    fi
    echo "bench: riser_small_dpm, $SIM_TIME s simulated from the loaded riser at t = $FROM s, work folder $TMP"
    cp -r "$FROM_CASE/system" "$FROM_CASE/constant" "$FROM_CASE/$TDIR" "$base/"
    ( cd "$base"
      foamDictionary -entry startFrom -set startTime system/controlDict >/dev/null
      foamDictionary -entry startTime -set "$FROM" system/controlDict >/dev/null )
fi
( cd "$base"
  foamDictionary -entry endTime -set "$END" system/controlDict >/dev/null
  foamDictionary -entry writeInterval -set 1000000 system/controlDict >/dev/null
  foamDictionary -entry functions -remove system/controlDict >/dev/null )

declare -A OF_W CF_W
for n in "${CORES[@]}"; do
    d="$TMP/of_np$n"
    cp -r "$base" "$d"
    ( cd "$d"
      if [ "$n" -gt 1 ]; then
          foamDictionary -entry numberOfSubdomains -set "$n" system/decomposeParDict >/dev/null
          foamDictionary -entry coeffs.n -set "(1 1 $n)" system/decomposeParDict >/dev/null
          decomposePar -latestTime > log.decomposePar 2>&1
      fi )
    t0=$(now)
    rc=0
    ( cd "$d"
      if [ "$n" -eq 1 ]; then
          $NICE DPMFoam > log.DPMFoam 2>&1
      else
          $NICE mpirun --allow-run-as-root -np "$n" -x WM_PROJECT_DIR DPMFoam -parallel \
              > log.DPMFoam 2>&1 </dev/null
      fi ) || rc=$?
    t1=$(now)
    if [ "$rc" -ne 0 ]; then
        # A failed peer run is reported, not fatal: the other runs still count.
        echo "dpmfoam cores=$n FAILED (exit $rc) after $(python3 -c "print('%.1f' % ($t1 - $t0))") s; the end of its log:"
        tail -n 25 "$d/log.DPMFoam" | sed 's/^/    /'
        continue
    fi
    OF_W[$n]=$(python3 -c "print('%.2f' % ($t1 - $t0))")
    parc=$(grep "Current number of parcels" "$d/log.DPMFoam" | tail -1 | awk '{print $NF}')
    # grep -m1, not "| head -1": head's early exit would kill grep with
    # SIGPIPE on a long log, and pipefail + set -e would end the script
    # without a word (the lost runs of 2026-12-21).
    parc0=$(grep -m1 "Current number of parcels" "$d/log.DPMFoam" | awk '{print $NF}')
    subc=$(grep "move-collide subCycles" "$d/log.DPMFoam" | awk '{s+=$1; k++} END {if (k) printf "%.1f", s/k; else print "NA"}')
    exe=$(grep "^ExecutionTime" "$d/log.DPMFoam" | tail -1 | awk '{print $3}')
    echo "load after dpmfoam np=$n: $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "dpmfoam cores=$n wall_s=${OF_W[$n]} exec_s_rank0=$exe parcels_first_step=$parc0 parcels_end=$parc mean_subcycles=$subc"
done

if [ ! -x "$BIN" ] && [ -z "${NO_BUILD:-}" ]; then
    ( cd "$ROOT" && cargo build --release )
fi
if [ -x "$BIN" ]; then
    sed "s/^duration = .*/duration = $END/" "$CASE/cfddem.toml" > "$TMP/cfddem.toml"
    if [ -n "$FROM" ]; then
        # The loaded state, not timed.
        ( cd "$ROOT" && $NICE "$BIN" run "$TMP/cfddem.toml" --threads 2 --duration "$FROM" --out "$TMP/cfddem_from" > "$TMP/cfddem_from.log" 2>&1 )
        echo "cfddem state at t = $FROM s: $(grep -o "[0-9]* particles" "$TMP/cfddem_from.log" | tail -1)"
    fi
    for n in "${CORES[@]}"; do
        out="$TMP/cfddem_t$n"
        if [ -n "$FROM" ]; then
            cp -r "$TMP/cfddem_from" "$out"
            t0=$(now)
            ( cd "$ROOT" && $NICE "$BIN" resume "$out" --duration "$END" --threads "$n" > "$TMP/cfddem_t$n.log" 2>&1 )
        else
            t0=$(now)
            ( cd "$ROOT" && $NICE "$BIN" run "$TMP/cfddem.toml" --threads "$n" --out "$out" > "$TMP/cfddem_t$n.log" 2>&1 )
        fi
        t1=$(now)
        CF_W[$n]=$(python3 -c "print('%.2f' % ($t1 - $t0))")
        parts=$(grep -o "[0-9]* particles" "$TMP/cfddem_t$n.log" | tail -1 | awk '{print $1}')
        echo "load after cfddem threads=$n: $(cut -d' ' -f1-3 /proc/loadavg)"
        echo "cfddem threads=$n wall_s=${CF_W[$n]} particles_end=$parts"
    done
else
    echo "cfddem: skipped, no binary at $BIN"
fi

for n in "${CORES[@]}"; do
    if [ -n "${CF_W[$n]:-}" ] && [ -n "${OF_W[$n]:-}" ]; then
        r=$(python3 -c "print('%.3f' % (${OF_W[$n]} / ${CF_W[$n]}))")
    else
        r=NA
    fi
    echo "RATIO case=riser_small threads=$n peer=dpmfoam speedup=$r"
done
