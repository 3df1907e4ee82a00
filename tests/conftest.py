"""Shared fixtures. Tests that need ../shared/ skip with a reason when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

# one BLAS thread, as scripts/test.sh runs the suite, set before numpy loads: plain pytest then
# runs what the README's command runs (fit paths and their timings included)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402

from faceset.model import store
from faceset.model.synthetic import synthetic_model

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path | None:
    """The development ``shared/`` folder beside the checkout, if there is one."""
    for parent in REPO.parents:
        candidate = parent / "shared"
        if (candidate / "models").is_dir():
            return candidate
    return None


@pytest.fixture(autouse=True)
def isolated_cache(tmp_path_factory, monkeypatch):
    """Every test gets an empty user cache and no FACESET_MODEL, so nothing leaks."""
    monkeypatch.setenv(store.ENV_CACHE, str(tmp_path_factory.mktemp("cache")))
    monkeypatch.delenv(store.ENV_MODEL, raising=False)
    store.clear_cache()
    yield
    store.clear_cache()


@pytest.fixture(scope="session")
def synthetic():
    return synthetic_model()


@pytest.fixture(scope="session")
def ict():
    """The ICT Face Model Light from ../shared/models (skips when it is not there)."""
    shared = shared_dir()
    path = shared / "models/ict-face-model-light/ict_face_model_light.npz" if shared else None
    if path is None or not path.is_file():
        pytest.skip("needs ../shared/models/ict-face-model-light (absent on a fresh clone)")
    from faceset.model.npz import load_npz

    return load_npz(path, name="ict")


def pytest_configure(config):
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")
