"""What is the same for every photo of a model, computed once and kept on disk.

A precomputation (the texture atlas with its mirror map, scalp, cheeks and opaque parts, ...)
is a set of named numpy arrays that depends only on the model and a few parameters. It is
stored as one ``.npz`` in ``<user cache>/precomputed/`` (beside the installed models,
``store.cache_dir``), named by its key: the SHA-256 of the model's exact fingerprint (its
arrays and regions, ``model_key``), the precomputation's name, its parameters and
``FORMAT_VERSION``. The file
holds its key, and is used only when the stored key equals the wanted one and every array is
readable: a file of another model, of an older format or a corrupt one is recomputed and
replaced (written atomically), never used. Arrays round-trip exactly.

The key also holds a digest of the source files of the modules that compute it
(``code_digest``), so that a change to that code rebuilds the cache without anyone having to
remember to; ``FORMAT_VERSION`` is raised when the layout of the stored arrays changes.
"""

from __future__ import annotations

import hashlib
import json
import sys
import warnings
import weakref
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from .morphable import MorphableModel

FORMAT_VERSION = 1
KEY_ENTRY = "__key__"
MODEL_ARRAYS = (
    "mean",
    "shape_basis",
    "triangles",
    "expression_basis",
    "colour_mean",
    "colour_basis",
    "uv",
    "triangle_uv",
    "landmarks",
)
_FINGERPRINTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def model_key(model: MorphableModel) -> str:
    """The SHA-256 of every array of the model, its regions included (once per model object).

    Exact, unlike ``fingerprint.fingerprint`` (which summarises the bases within a tolerance,
    to recognise a re-conversion of a published model, and leaves the regions out), and
    cheaper: the arrays' bytes are hashed as they are, without a float64 copy."""
    key = _FINGERPRINTS.get(model)
    if key is None:
        digest = hashlib.sha256()
        arrays = [(name, getattr(model, name)) for name in MODEL_ARRAYS]
        arrays += [(f"region:{name}", index) for name, index in sorted(model.regions.items())]
        for name, value in arrays:
            if value is None:
                continue
            value = np.ascontiguousarray(value)
            digest.update(f"{name}:{value.dtype.str}:{value.shape};".encode())
            digest.update(memoryview(value).cast("B"))
        key = _FINGERPRINTS[model] = digest.hexdigest()
    return key


def code_digest(modules: Iterable[str]) -> str:
    """The SHA-256 of the source files of the named (imported) modules."""
    digest = hashlib.sha256()
    for name in sorted(modules):
        digest.update(name.encode())
        digest.update(Path(sys.modules[name].__file__).read_bytes())
    return digest.hexdigest()


def precomputation_key(model: MorphableModel, name: str, params: dict) -> str:
    """The key of precomputation ``name`` with ``params`` (JSON values) for ``model``."""
    text = json.dumps(
        {"model": model_key(model), "name": name, "params": params, "format": FORMAT_VERSION},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def cache_path(model: MorphableModel, name: str, params: dict) -> Path:
    from .store import cache_dir

    key = precomputation_key(model, name, params)
    return cache_dir() / "precomputed" / f"{name}-{key[:24]}.npz"


def _read(path: Path, key: str) -> dict[str, np.ndarray] | None:
    """The arrays stored at ``path`` if its key is ``key`` and it reads whole, else None."""
    try:
        with np.load(path, allow_pickle=False) as stored:
            if KEY_ENTRY not in stored.files or str(stored[KEY_ENTRY]) != key:
                return None
            return {name: stored[name] for name in stored.files if name != KEY_ENTRY}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None


def cached_arrays(
    model: MorphableModel,
    name: str,
    params: dict,
    compute: Callable[[], dict[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """The arrays of precomputation ``name`` for ``model`` and ``params``: read from the
    cache when a valid copy is there, else ``compute()``d and written to it."""
    key = precomputation_key(model, name, params)
    path = cache_path(model, name, params)
    found = _read(path, key) if path.is_file() else None
    if found is not None:
        return found
    arrays = {k: np.asarray(v) for k, v in compute().items()}
    if KEY_ENTRY in arrays:
        raise ValueError(f"{KEY_ENTRY} is reserved")
    try:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **{KEY_ENTRY: np.asarray(key)}, **arrays)
    except OSError as exc:
        warnings.warn(
            f"faceset: cannot write the model cache {path} ({exc}): every run recomputes it",
            stacklevel=2,
        )
    return arrays
