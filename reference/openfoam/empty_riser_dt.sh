#!/usr/bin/env bash
# The empty riser of empty_riser/ at another time step, in both codes: does
# the 1 % comparison at t = 0.1 s (gas/openfoam_empty_riser) depend on dt?
#
#   reference/openfoam/empty_riser_dt.sh DT OUT     # e.g. 2.5e-5 /tmp/riser_dt
#   NY=15 reference/openfoam/empty_riser_dt.sh 5e-5 OUT   # 15 cells across the depth
#
# NY (default 5, the committed grid) sets the cells across the 6 mm depth
# in both codes; keep it odd, so that a cell row is centred at y = 3 mm
# where the profiles are taken. (2026-12-15: with NY=15 icoFoam's pFinal
# solve, GAMG to 1e-6 with relTol 0 as committed, hit its 1000-iteration
# cap in every step on the 0.4 mm cells, about 30 s per step, so that run
# was stopped after 11 steps.)
#
# 1. icoFoam from the committed dictionaries with deltaT = DT (the write
#    interval kept at 0.02 s), in $WORK/empty_riser_dt, extracted by
#    extract_riser.py into OUT/openfoam/ (about 20 min on 1 core at 2.5e-5).
# 2. cfddem's gas/openfoam_empty_riser check with dt = DT against that run
#    (a copy of the check under OUT/tree/, whose reference folder points at
#    OUT/openfoam), output in OUT/verify/ and OUT/verify.txt.
# 3. The OpenFOAM run at DT against the committed one at 5e-5 s: the largest
#    profile difference over the peak and the pressure drop z = 0.1..1.4 m,
#    in OUT/openfoam_dt_effect.txt.
# CFDDEM_ONLY=1 skips OpenFOAM: cfddem at DT and NY against the committed
# icoFoam run (5e-5 s, 5 cells across), to see how far cfddem itself moves.
# Needs target/release/cfddem (cargo build --release); installs OpenFOAM
# like run.sh when it is missing. SKIP_FOAM=1 reuses a finished icoFoam run
# in $WORK/empty_riser_dt (its controlDict must hold deltaT = DT).
set -euo pipefail

DT=${1:?usage: empty_riser_dt.sh DT OUT}
OUT=${2:?usage: empty_riser_dt.sh DT OUT}
NY=${NY:-5}
# ensure_openfoam, prepare, run_riser_commands, RISER_CMDS, HERE, WORK, NICE.
. "$(dirname "$0")/run.sh"
ROOT=$(cd "$HERE/../.." && pwd)
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
[ -x "$ROOT/target/release/cfddem" ] || { echo "build cfddem first: cargo build --release" >&2; exit 2; }

# cfddem's check at DT and NY against the extracted icoFoam results in $1:
# a copy of the check under OUT/tree/ whose reference folder points there.
cfddem_check() {
    local t="$OUT/tree"
    rm -rf "$t"
    mkdir -p "$t/verification/gas" "$t/reference/openfoam"
    cp -r "$ROOT/verification/gas/openfoam_empty_riser" "$t/verification/gas/"
    sed -i "s/^dt = .*/dt = $DT/; s/^cells = \[28, 5, 628\]/cells = [28, $NY, 628]/" "$t/verification/gas/openfoam_empty_riser/case.toml"
    ln -s "$1" "$t/reference/openfoam/empty_riser"
    ( cd "$ROOT" && target/release/cfddem verify openfoam_empty_riser --full \
          --root "$t/verification" --out "$OUT/verify" ) | tee "$OUT/verify.txt" || true
}

if [ -n "${CFDDEM_ONLY:-}" ]; then
    cfddem_check "$HERE/empty_riser"
    exit 0
fi

# 1. OpenFOAM at DT.
ensure_openfoam
d="$WORK/empty_riser_dt"
[ "$NY" = 5 ] || d="$WORK/empty_riser_dt_ny$NY"
if [ -z "${SKIP_FOAM:-}" ]; then
    prepare empty_riser "$d"
    every=$(python3 -c "print(round(0.02 / $DT))")
    sed -i "s/^deltaT .*/deltaT          $DT;/; s/^writeInterval .*/writeInterval   $every;/" "$d/system/controlDict"
    sed -i "s/(28 5 /(28 $NY /" "$d/system/blockMeshDict"
    echo "icoFoam at deltaT = $DT s to t = 0.1 s"
    run_riser_commands "$d"
fi
ran=$(sed -n 's/^deltaT *\([^;]*\);.*/\1/p' "$d/system/controlDict")
python3 -c "import sys; sys.exit(float('$ran') != float('$DT'))" || { echo "$d was run at deltaT = $ran, not $DT" >&2; exit 2; }
grep -q "(28 $NY " "$d/system/blockMeshDict" || { echo "$d was not run with $NY cells across the depth" >&2; exit 2; }
python3 "$HERE/extract_riser.py" "$d" "$OUT/openfoam" --version "$(foam_version)" --solver icoFoam --commands "${RISER_CMDS[@]}"

# 2. cfddem at DT against it.
cfddem_check "$OUT/openfoam"

# 3. OpenFOAM at DT against OpenFOAM at 5e-5 s.
python3 - "$HERE/empty_riser" "$OUT/openfoam" <<'EOF' | tee "$OUT/openfoam_dt_effect.txt"
import csv, json, sys
def profiles(folder):
    rows = {}
    with open(folder + "/profiles.csv") as f:
        for r in csv.DictReader(f):
            rows.setdefault((r["target_height_m"], r["x_m"]), []).append(float(r["uz_m_s"]))
    return {k: sum(v) / len(v) for k, v in rows.items()}
a, b = profiles(sys.argv[1]), profiles(sys.argv[2])
for h in sorted({k[0] for k in a}):
    keys = [k for k in a if k[0] == h]
    peak = max(abs(a[k]) for k in keys)
    diff = max(abs(b[k] - a[k]) for k in keys)
    print("z = %s m: largest u_z change %.4f m/s, %.3f %% of the peak %.4f m/s" % (h, diff, 100 * diff / peak, peak))
sa, sb = (json.load(open(f + "/stats.json")) for f in sys.argv[1:3])
key = "p_z0.1_minus_z1.4_Pa"
print("pressure drop z = 0.1..1.4 m: %.3f Pa at 5e-5 s, %.3f Pa at this step (%+.2f %%)" % (sa[key], sb[key], 100 * (sb[key] / sa[key] - 1)))
EOF
