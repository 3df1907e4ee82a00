#!/usr/bin/env bash
# Install faceset with its test tools into a virtual environment, lint, and run the tests.
# FACESET_VENV picks the environment (default .venv); extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${FACESET_VENV:-.venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -e ".[dev]"
# two cores: one numba pool, no BLAS oversubscription
export NUMBA_NUM_THREADS="${NUMBA_NUM_THREADS:-2}" OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
"$venv/bin/ruff" check src tests bench
"$venv/bin/ruff" format --check src tests bench
"$venv/bin/python" -m pytest -q "$@"
