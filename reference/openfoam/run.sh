#!/usr/bin/env bash
# Reruns the OpenFOAM reference cases for cfddem's gas phase from their
# committed dictionaries and re-extracts the CSV/JSON results.
#
#   reference/openfoam/run.sh                    # all cases
#   reference/openfoam/run.sh empty_riser        # one case
#   EXTRACT_ONLY=1 reference/openfoam/run.sh     # re-extract from _work/
#
# Case runs happen in reference/openfoam/_work/<case> (git-ignored); the
# extracted files land in reference/openfoam/<case>/.
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
WORK=${WORK:-$HERE/_work}
NICE=${NICE:-nice -n 10}
CASES=("$@")
[ ${#CASES[@]} -eq 0 ] && CASES=(empty_riser scalar_transport)

ensure_openfoam() {
    if ! command -v icoFoam >/dev/null 2>&1 || ! command -v blockMesh >/dev/null 2>&1; then
        echo "OpenFOAM not found: installing the Debian package 'openfoam'"
        apt-get update
        DEBIAN_FRONTEND=noninteractive apt-get install -y openfoam
    fi
    # Debian's etc/bashrc is broken; this is all the solvers need.
    export WM_PROJECT_DIR=/usr/share/openfoam
}

prepare() {  # copy case $1's committed dictionaries into a fresh folder ($2, default $WORK/$1)
    local c=$1 d=${2:-$WORK/$1}
    rm -rf "$d"
    mkdir -p "$d"
    cp -r "$HERE/$c/system" "$HERE/$c/constant" "$HERE/$c/0.orig" "$d/"
    cp -r "$d/0.orig" "$d/0"
}

foam_version() {
    local pkg
    pkg=$(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || echo unknown)
    echo "OpenFOAM v1912 (Debian package openfoam $pkg)"
}

# The empty riser's commands, as run in its folder and as meta.json lists them.
RISER_CMDS=("blockMesh" "topoSet" "icoFoam" "postProcess -func writeCellCentres -latestTime")

run_riser_commands() {  # in folder $1, a prepared empty-riser case
    ( cd "$1"
      blockMesh > log.blockMesh 2>&1
      topoSet > log.topoSet 2>&1
      $NICE icoFoam > log.icoFoam 2>&1
      postProcess -func writeCellCentres -latestTime > log.writeCellCentres 2>&1 )
}

run_empty_riser() {
    local c=empty_riser d="$WORK/empty_riser"
    if [ -z "${EXTRACT_ONLY:-}" ]; then
        prepare $c
        echo "[$c] icoFoam: 2000 steps of 5e-5 s (about 10-20 min on 1 core)"
        run_riser_commands "$d"
    fi
    python3 "$HERE/extract_riser.py" "$d" "$HERE/$c" \
        --version "$(foam_version)" --solver icoFoam --commands "${RISER_CMDS[@]}"
}

run_scalar_transport() {
    local c=scalar_transport d="$WORK/scalar_transport"
    local cmds=("blockMesh" "scalarTransportFoam" "postProcess -func writeCellCentres -time 0")
    if [ -z "${EXTRACT_ONLY:-}" ]; then
        prepare $c
        ( cd "$d"
          blockMesh > log.blockMesh 2>&1
          $NICE scalarTransportFoam > log.scalarTransportFoam 2>&1
          postProcess -func writeCellCentres -time 0 > log.writeCellCentres 2>&1 )
    fi
    python3 "$HERE/extract_scalar.py" "$d" "$HERE/$c" \
        --version "$(foam_version)" --solver scalarTransportFoam --commands "${cmds[@]}"
}

# Sourced (by empty_riser_dt.sh) for its functions only.
[ "${BASH_SOURCE[0]}" = "$0" ] || return 0

ensure_openfoam
for c in "${CASES[@]}"; do
    case $c in
        empty_riser) run_empty_riser ;;
        scalar_transport) run_scalar_transport ;;
        *) echo "unknown case: $c" >&2; exit 2 ;;
    esac
done
