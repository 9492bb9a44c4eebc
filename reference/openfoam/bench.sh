#!/usr/bin/env bash
# Timing benchmark: the empty riser (28 x 5 x 628 cells, dt = 5e-5 s) in
# OpenFOAM icoFoam on 1 and 2 cores, and in cfddem on the same case.
#
#   reference/openfoam/bench.sh              # 200 steps from rest
#   NSTEPS=400 P_SOLVER=PCG reference/openfoam/bench.sh
#   NO_BUILD=1 ...   do not run 'cargo build --release' if the binary is missing
#   SKIP_CFDDEM=1 ...  OpenFOAM only
#
# OpenFOAM seconds per step = ExecutionTime difference between step SKIP and
# the last step, divided by the number of steps (the first SKIP = 10 steps,
# mesh reading and solver set-up, are left out).
set -euo pipefail

HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
NSTEPS=${NSTEPS:-200}
SKIP=${SKIP:-10}
P_SOLVER=${P_SOLVER:-GAMG}     # GAMG (best on this grid) or PCG
CORES=(1 2)
NICE=${NICE:-nice -n 10}
DT=5e-05

if ! command -v icoFoam >/dev/null 2>&1 || ! command -v blockMesh >/dev/null 2>&1; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y openfoam
fi
export WM_PROJECT_DIR=/usr/share/openfoam

TMP=$(mktemp -d /tmp/cfddem-bench.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
echo "bench: empty_riser, $NSTEPS steps of $DT s from rest, pressure solver $P_SOLVER, work folder $TMP"

# ---- case set-up (shared by the 1- and 2-core runs)
base="$TMP/base"
mkdir -p "$base"
cp -r "$HERE/empty_riser/system" "$HERE/empty_riser/constant" "$base/"
cp -r "$HERE/empty_riser/0.orig" "$base/0"
( cd "$base"
  endt=$(python3 -c "print($NSTEPS*$DT)")
  foamDictionary -entry endTime -set "$endt" system/controlDict >/dev/null
  foamDictionary -entry writeInterval -set $((NSTEPS + 1000)) system/controlDict >/dev/null
  foamDictionary -entry functions -remove system/controlDict >/dev/null
  if [ "$P_SOLVER" = PCG ]; then
      foamDictionary -entry solvers.p -set '{solver PCG; preconditioner DIC; tolerance 1e-06; relTol 0.05;}' system/fvSolution >/dev/null
      foamDictionary -entry solvers.pFinal -set '{solver PCG; preconditioner DIC; tolerance 1e-06; relTol 0;}' system/fvSolution >/dev/null
  fi
  blockMesh > log.blockMesh 2>&1 )

declare -A OF_S
for n in "${CORES[@]}"; do
    d="$TMP/of_np$n"
    cp -r "$base" "$d"
    ( cd "$d"
      if [ "$n" -eq 1 ]; then
          $NICE icoFoam > log.icoFoam 2>&1
      else
          foamDictionary -entry numberOfSubdomains -set "$n" system/decomposeParDict >/dev/null
          foamDictionary -entry coeffs.n -set "(1 1 $n)" system/decomposeParDict >/dev/null
          decomposePar > log.decomposePar 2>&1
          $NICE mpirun --allow-run-as-root -np "$n" -x WM_PROJECT_DIR icoFoam -parallel \
              > log.icoFoam 2>&1 </dev/null
      fi )
    read -r es cs its nst < <(python3 "$HERE/bench_steps.py" "$d/log.icoFoam" "$SKIP")
    OF_S[$n]=$es
    echo "load after np=$n: $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "openfoam cores=$n s_per_step_exec=$es s_per_step_clock=$cs p_iters_per_step=$its steps_timed=$nst solver=$P_SOLVER"
done

# ---- cfddem on the same case
declare -A CF_S
TOML="$ROOT/reference/openfoam/bench/empty_riser.toml"
BIN="$ROOT/target/release/cfddem"
cfd_ok=1
if [ -n "${SKIP_CFDDEM:-}" ]; then
    echo "cfddem: skipped (SKIP_CFDDEM set)"; cfd_ok=0
elif [ ! -f "$TOML" ]; then
    echo "cfddem: skipped, case file $TOML is missing"; cfd_ok=0
elif [ ! -x "$BIN" ]; then
    if [ -f "$ROOT/Cargo.toml" ] && [ -z "${NO_BUILD:-}" ]; then
        echo "cfddem: binary missing, running cargo build --release"
        ( cd "$ROOT" && cargo build --release )
    fi
    [ -x "$BIN" ] || { echo "cfddem: skipped, no binary at $BIN"; cfd_ok=0; }
fi
if [ $cfd_ok -eq 1 ]; then
    for n in "${CORES[@]}"; do
        out="$TMP/cfddem_t$n"
        mkdir -p "$out"
        # The same number of steps as OpenFOAM: the duration set to NSTEPS dt.
        sed "s/^duration = .*/duration = $(python3 -c "print($NSTEPS*$DT)")/" "$TOML" > "$TMP/empty_riser.toml"
        if ( cd "$ROOT" && "$BIN" run "$TMP/empty_riser.toml" --threads "$n" --out "$out" \
                > "$TMP/cfddem_t$n.log" 2>&1 ); then
            v=$(python3 - "$out/summary.json" <<'PY'
import json, sys
def find(o):
    if isinstance(o, dict):
        if "seconds_per_gas_step" in o:
            return o["seconds_per_gas_step"]
        for v in o.values():
            r = find(v)
            if r is not None:
                return r
    if isinstance(o, list):
        for v in o:
            r = find(v)
            if r is not None:
                return r
    return None
try:
    r = find(json.load(open(sys.argv[1])))
except (OSError, ValueError):
    r = None
print("" if r is None else r)
PY
)
            if [ -n "$v" ]; then
                CF_S[$n]=$v
                its=$(python3 -c "import json; s=json.load(open('$out/summary.json')); print(s.get('pressure_iterations_per_step'), s.get('momentum_iterations_per_step'))")
                echo "cfddem threads=$n seconds_per_gas_step=$v pressure_iters_per_step/momentum_iters_per_step=${its// //}"
            else
                echo "cfddem threads=$n: no seconds_per_gas_step in $out/summary.json, skipped"
            fi
        else
            echo "cfddem threads=$n: run failed (last lines of its log follow), skipped"
            tail -n 5 "$TMP/cfddem_t$n.log"
        fi
    done
fi

for n in "${CORES[@]}"; do
    if [ -n "${CF_S[$n]:-}" ]; then
        r=$(python3 -c "print('%.3f' % (${OF_S[$n]} / ${CF_S[$n]}))")
    else
        r=NA
    fi
    echo "RATIO case=empty_riser threads=$n peer=openfoam speedup=$r"
done
