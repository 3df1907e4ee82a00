#!/usr/bin/env bash
# Install faceset with its test tools into a virtual environment, lint, and run the tests.
# FACESET_VENV picks the environment (default .venv); extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${FACESET_VENV:-.venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -e ".[dev]"
# the optional MediaPipe landmarker (src/faceset/image/mesh.py): the 0.10.14 wheel bundles its
# face mesh (1.2.x wheels bundle no models); installed without its declared dependencies,
# which clash with ours (opencv-contrib-python beside the headless build, protobuf<5). Where no
# wheel exists (other platforms or Pythons) its tests skip.
"$venv/bin/python" -m pip install --quiet --no-deps "mediapipe==0.10.14" \
    && "$venv/bin/python" -m pip install --quiet absl-py flatbuffers \
    || echo "mediapipe 0.10.14 is not installable here: the MediaPipe landmarker's tests skip"
# two cores: one numba pool, no BLAS oversubscription
export NUMBA_NUM_THREADS="${NUMBA_NUM_THREADS:-2}" OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
"$venv/bin/ruff" check src tests bench
"$venv/bin/ruff" format --check src tests bench
"$venv/bin/python" -m pytest -q "$@"
