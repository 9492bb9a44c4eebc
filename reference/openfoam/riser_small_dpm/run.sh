#!/usr/bin/env bash
# Reruns the DPMFoam reduced riser from the committed dictionaries and
# extracts the reference files (profiles.csv, series.csv, stats.json,
# meta.json) into this folder.
#
#   reference/openfoam/riser_small_dpm/run.sh            # END_TIME=0.6 AVG_START=0.3
#   EXTRACT_ONLY=1 reference/openfoam/riser_small_dpm/run.sh
#   RESUME=1 END_TIME=1.0 AVG_START=0.7 OUT=reference/openfoam/riser_small_dpm/to1.0 \
#       reference/openfoam/riser_small_dpm/run.sh   # continue to 1.0 s (the to1.0/ reference)
#   FEED=batches END_TIME=0.1 AVG_START=0.05 OUT=/tmp/trial reference/openfoam/riser_small_dpm/run.sh
#
# The feed (make_feed.py writes constant/feedInjections): FEED=patch (the
# default, the committed reference) is v1912's patchInjection, which does
# not check for overlaps; FEED=batches is manualInjection batches every
# 0.5 ms at positions clear of the earlier parcels' predicted positions
# (a trial: it does not keep the feed zone quiet, see the README).
# COLLISION_STEPS sets collisionResolutionSteps (default 28). DPMFoam writes
# three log lines per injector and step; the log filter below folds them
# into one "Injector feed" entry with the summed counts.
#
# OUT=DIR writes the extracted files there instead (a trial run that is not
# to replace the reference). The run happens in reference/openfoam/_work/riser_small_dpm (git-ignored),
# serial, under nice -n 10 (72 CPU minutes, 78 wall, to 0.6 s on 2026-12-21:
# 0.11 s per gas step in the empty riser, 0.75 s at 10,000 parcels).
set -euo pipefail

HERE=$(cd "$(dirname "$0")" && pwd)
OF=$(cd "$HERE/.." && pwd)
WORK=${WORK:-$OF/_work}
D="$WORK/riser_small_dpm"
NICE=${NICE:-nice -n 10}
END_TIME=${END_TIME:-0.6}
AVG_START=${AVG_START:-0.3}
V_REF=${V_REF:-0.5}
OUT=${OUT:-$HERE}
FEED=${FEED:-patch}
COLLISION_STEPS=${COLLISION_STEPS:-28}
case "$FEED" in batches) FEED_ARGS="--end $END_TIME" ;; patch) FEED_ARGS="--patch" ;;
    *) echo "FEED must be batches or patch, not '$FEED'" >&2; exit 2 ;; esac

if ! command -v DPMFoam >/dev/null 2>&1 || ! command -v blockMesh >/dev/null 2>&1; then
    echo "OpenFOAM not found: installing the Debian package 'openfoam'"
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y openfoam
fi
export WM_PROJECT_DIR=/usr/share/openfoam   # Debian's etc/bashrc is broken

# DPMFoam with its log folded (see above), on stdout.
run_dpm() {
    $NICE DPMFoam 2>&1 | awk '
        /^ *Injector [^ ]*:$/ { nin++; next }
        /^ *- parcels added/ { split($0, a, "="); pa += a[2]; next }
        /^ *- mass introduced/ { split($0, a, "="); ma += a[2]; next }
        /^ *Parcel fate: system/ && nin > 0 {
            printf "    Injector feed (%d models):\n      - parcels added               = %d\n      - mass introduced             = %.10g\n", nin, pa, ma
            nin = 0; pa = 0; ma = 0 }
        { print }'
}

CMDS=("python3 contact_mapping.py $V_REF (values set with foamDictionary)" "python3 make_feed.py . $FEED_ARGS" "blockMesh" "topoSet" "createPatch -overwrite" "DPMFoam" "postProcess -func writeCellCentres -time 0")
# (RESUME=1 with EXTRACT_ONLY=1 extracts a continued run: its commands list
# the continuation too.)
[ -n "${RESUME:-}" ] && CMDS+=("DPMFoam continued from the latest time folder to $END_TIME (RESUME=1)")
if [ -n "${RESUME:-}" ] && [ -z "${EXTRACT_ONLY:-}" ]; then
    # Continue the run in $D from its latest time folder to END_TIME,
    # appending to its log (extract_dpm.py joins the ExecutionTime counts).
    if [ ! -f "$D/log.DPMFoam" ]; then
        echo "RESUME=1 needs an earlier run in $D (run this script without RESUME first)" >&2
        exit 2
    fi
    ( cd "$D"
      foamDictionary -entry startFrom -set latestTime system/controlDict >/dev/null
      foamDictionary -entry endTime -set "$END_TIME" system/controlDict >/dev/null
      echo "[riser_small_dpm] DPMFoam continued from t = $(foamListTimes -latestTime 2>/dev/null | tail -1) s to $END_TIME s (serial, $NICE)"
      s0=$(date +%s)
      run_dpm >> log.DPMFoam
      echo $(( $(cat wall_seconds.txt 2>/dev/null || echo 0) + $(date +%s) - s0 )) > wall_seconds.txt )
elif [ -z "${EXTRACT_ONLY:-}" ]; then
    rm -rf "$D"; mkdir -p "$D"
    cp -r "$HERE/system" "$HERE/constant" "$HERE/0.orig" "$D/"
    cp -r "$D/0.orig" "$D/0"
    ( cd "$D"
      python3 "$HERE/contact_mapping.py" "$V_REF" > contact_mapping.json
      # The feed first: kinematicCloudProperties #includes its output.
      python3 "$HERE/make_feed.py" . $FEED_ARGS > log.make_feed
      get() { python3 -c "import json,sys; print(repr(json.load(open('contact_mapping.json'))['$1']))"; }
      K=constant/kinematicCloudProperties
      foamDictionary -entry constantProperties.youngsModulus -set "$(get youngsModulus)" $K >/dev/null
      foamDictionary -entry constantProperties.poissonsRatio -set "$(get poissonsRatio)" $K >/dev/null
      P=subModels.pairCollisionCoeffs
      foamDictionary -entry $P.pairSpringSliderDashpotCoeffs.alpha -set "$(get alpha_pair)" $K >/dev/null
      foamDictionary -entry $P.pairSpringSliderDashpotCoeffs.b -set "$(get b)" $K >/dev/null
      foamDictionary -entry $P.wallSpringSliderDashpotCoeffs.alpha -set "$(get alpha_wall)" $K >/dev/null
      foamDictionary -entry $P.wallSpringSliderDashpotCoeffs.b -set "$(get b)" $K >/dev/null
      foamDictionary -entry $P.wallSpringSliderDashpotCoeffs.youngsModulus -set "$(get wall_youngsModulus)" $K >/dev/null
      foamDictionary -entry $P.wallSpringSliderDashpotCoeffs.poissonsRatio -set "$(get wall_poissonsRatio)" $K >/dev/null
      foamDictionary -entry $P.pairSpringSliderDashpotCoeffs.collisionResolutionSteps -set "$COLLISION_STEPS" $K >/dev/null
      foamDictionary -entry $P.wallSpringSliderDashpotCoeffs.collisionResolutionSteps -set "$COLLISION_STEPS" $K >/dev/null
      foamDictionary -entry endTime -set "$END_TIME" system/controlDict >/dev/null
      blockMesh > log.blockMesh 2>&1
      topoSet > log.topoSet 2>&1
      createPatch -overwrite > log.createPatch 2>&1
      echo "[riser_small_dpm] DPMFoam to t = $END_TIME s (serial, $NICE)"
      s0=$(date +%s)
      run_dpm > log.DPMFoam
      echo $(( $(date +%s) - s0 )) > wall_seconds.txt
      postProcess -func writeCellCentres -time 0 > log.writeCellCentres 2>&1 )
fi
mkdir -p "$OUT"
# --end: the run's state at END_TIME, also after it has been continued
# further (EXTRACT_ONLY=1 END_TIME=1.0 ... reproduces to1.0/; the wall time
# is then null: only the whole run's is known).
python3 "$HERE/extract_dpm.py" "$D" "$OUT" --avg-start "$AVG_START" --end "$END_TIME" \
    --version "OpenFOAM v1912 (Debian package openfoam $(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || echo unknown))" \
    --commands "${CMDS[@]}"
