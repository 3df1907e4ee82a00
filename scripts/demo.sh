#!/usr/bin/env bash
# Install faceset into a virtual environment and run its main job on the demo photo.
# FACESET_VENV picks the environment (default .venv); extra arguments go to `faceset demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${FACESET_VENV:-.venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -e ".[demo]"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
"$venv/bin/faceset" demo "$@"
echo "faceset is installed in $venv: run $venv/bin/faceset, or 'source $venv/bin/activate' first to type faceset"
