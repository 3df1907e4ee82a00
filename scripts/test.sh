#!/usr/bin/env bash
# Install faceset with its test tools into a virtual environment, lint, and run the tests.
# FACESET_VENV picks the environment (default .venv); extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${FACESET_VENV:-.venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -e ".[dev]"
# the optional MediaPipe attention landmarker (src/faceset/image/mesh.py; the bundled
# `facemesh` landmarker needs only the dev extra's ai-edge-litert): the 0.10.14 wheel bundles
# its face mesh (1.x wheels bundle no models). Its declared dependencies clash with ours
# (opencv-contrib-python beside the headless build, protobuf<5, jax), so it and the four it
# needs are installed with --no-deps, which also keeps pip from printing its conflict report
# (`pip check` lists them). Where no wheel exists (other platforms, Python 3.13+) its tests skip.
"$venv/bin/python" -m pip install --quiet --no-deps \
    "mediapipe==0.10.14" absl-py flatbuffers protobuf attrs 2>/dev/null \
    || echo "mediapipe 0.10.14 is not installable here: the MediaPipe landmarker's tests skip"
# two cores: one numba pool, no BLAS oversubscription
export NUMBA_NUM_THREADS="${NUMBA_NUM_THREADS:-2}" OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
"$venv/bin/ruff" check src tests bench
"$venv/bin/ruff" format --check src tests bench
"$venv/bin/python" -m pytest -q "$@"
