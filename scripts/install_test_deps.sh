#!/usr/bin/env bash
# Installs what the optional read-back tests need, into .venv-test/ at the
# repository root (git-ignored): the VTK Python package from PyPI, which
# tests/vtk_readback.rs uses to read cfddem's ParaView files with the real
# VTK library; and Debian's `chromium`, which tests/report_chromium.rs uses
# to render the validation report headless.
#
#   scripts/install_test_deps.sh
#
# Needs python3 with venv (Debian: apt-get install -y python3-venv) and
# apt-get (as root) for chromium.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
    echo "chromium missing: installing Debian's chromium"
    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium ||
        echo "warning: chromium not installed; tests/report_chromium.rs will say it skipped"
fi
if ! python3 -m venv --help >/dev/null 2>&1; then
    echo "python3 venv missing: installing python3-venv"
    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y python3-venv
fi
python3 -m venv .venv-test
.venv-test/bin/pip install --quiet --upgrade pip
.venv-test/bin/pip install --quiet "vtk>=9.2"
.venv-test/bin/python -c "import vtk; print('VTK', vtk.vtkVersion.GetVTKVersion(), 'installed in .venv-test')"
