"""Fingerprints of converted model arrays, to catch a changed or corrupt model download.

Integer arrays (topology, UV indices, landmarks) and the float32 mean shape (parsed from the
same decimal text on every machine) are hashed exactly. The mode deltas are summarised by their
sum, sum of absolute values and sum of squares in float64, compared to a relative 1e-5: the
rounding of a re-conversion (float16 versus float32 deltas, unbiased) moves these by about
1e-8, while one vertex moved by 1 cm in one mode moves the sum of squares by about 1e-4.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .morphable import MorphableModel

RELATIVE_TOLERANCE = 1e-5


def fingerprint(model: MorphableModel) -> dict:
    """A JSON-friendly summary of a model's arrays (see the module docstring)."""
    digest = hashlib.sha256()
    for arr in (model.triangles, model.triangle_uv, model.landmarks):
        if arr is not None:
            digest.update(np.ascontiguousarray(arr, dtype=np.int32).tobytes())
    mean_digest = hashlib.sha256(np.ascontiguousarray(model.mean, np.float32).tobytes())
    stats = {}
    for key in ("shape_basis", "expression_basis", "uv"):
        arr = getattr(model, key)
        if arr is None:
            continue
        a = np.asarray(arr, dtype=np.float64)
        stats[key] = [float(a.sum()), float(np.abs(a).sum()), float(np.square(a).sum())]
    return {
        "vertices": model.n_vertices,
        "shape_modes": model.n_shape_modes,
        "expressions": model.n_expressions,
        "topology_sha256": digest.hexdigest(),
        "mean_sha256": mean_digest.hexdigest(),
        "stats": stats,
    }


def mismatch(actual: dict, expected: dict) -> str | None:
    """Why ``actual`` differs from ``expected`` (None when they agree)."""
    for key in ("vertices", "shape_modes", "expressions", "topology_sha256", "mean_sha256"):
        if actual[key] != expected[key]:
            return f"{key} is {actual[key]}, expected {expected[key]}"
    for key, want in expected["stats"].items():
        got = actual["stats"].get(key)
        if got is None:
            return f"{key} is missing"
        total, absolute, squares = want
        if (
            abs(got[0] - total) > RELATIVE_TOLERANCE * max(absolute, 1e-12)
            or abs(got[1] - absolute) > RELATIVE_TOLERANCE * max(absolute, 1e-12)
            or abs(got[2] - squares) > RELATIVE_TOLERANCE * max(squares, 1e-12)
        ):
            return f"the values of {key} differ from the published model"
    return None
