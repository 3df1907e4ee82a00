"""import_released: a package that keeps an exception from its import no longer keeps the
importing caller's locals alive."""

from __future__ import annotations

import gc
import importlib
import sys
import weakref

import pytest

from faceset.released_import import import_released

KEEPER = """
try:
    import a_module_that_is_not_installed_anywhere
except ImportError as error:
    kept = error
"""


class Big:
    """Something a caller holds while it imports (a photo-sized array, say)."""


@pytest.fixture
def package(tmp_path, monkeypatch):
    root = tmp_path / "keeperpkg"
    root.mkdir()
    (root / "__init__.py").write_text("")
    (root / "keeper.py").write_text(KEEPER)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "keeperpkg.keeper"
    for name in [n for n in sys.modules if n.startswith("keeperpkg")]:
        del sys.modules[name]


def _import_holding(load, name: str) -> weakref.ref:
    held = Big()
    load(name)
    return weakref.ref(held)


def test_a_kept_import_error_pins_the_importer_without_it(package):
    alive = _import_holding(importlib.import_module, package)
    gc.collect()
    assert alive() is not None  # the traceback's frames hold the caller's local


def test_import_released_lets_the_importer_go(package):
    alive = _import_holding(import_released, package)
    gc.collect()
    assert alive() is None
    kept = sys.modules[package].kept
    assert isinstance(kept, ImportError) and kept.__traceback__ is None
