"""The distinct corners of a glTF mesh (texture/gltf.py corner_vertices)."""

from __future__ import annotations

import numpy as np

from faceset.texture.gltf import corner_vertices


def _by_unique(triangles, corner_uv):
    keys = np.concatenate(
        [triangles.reshape(-1, 1).astype(np.float64), np.round(corner_uv.reshape(-1, 2), 6)], 1
    )
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)


def test_corner_vertices_are_numpy_s_unique_rows(synthetic):
    """The same rows in the same order and the same row of each corner as np.unique with an
    axis gives: on a model's seams, and on many repeated (vertex, UV) pairs that differ only
    past the sixth decimal or in one coordinate."""
    rng = np.random.default_rng(0)
    triangles = rng.integers(0, 40, (2000, 3))
    corner_uv = np.round(rng.random((2000, 3, 2)), 1) + rng.choice([0.0, 1e-8, 1e-3], (2000, 3, 2))
    for t, uv in ((synthetic.triangles, synthetic.corner_uv), (triangles, corner_uv)):
        unique, inverse = corner_vertices(t, uv)
        want_unique, want_inverse = _by_unique(t, uv)
        assert np.array_equal(unique, want_unique) and np.array_equal(inverse, want_inverse)
        assert len(unique) < 3 * len(t)  # corners were shared
        assert np.array_equal(unique[inverse, 0], t.reshape(-1))
