"""Triangle and vertex normals (numba)."""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS


@numba.njit(cache=True, inline="always", **KERNEL_OPTIONS)
def face_normal(vertices, triangles, t):
    """(x, y, z) of (v1 - v0) x (v2 - v0) of triangle ``t``: outward, twice its area long."""
    i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
    ax = vertices[i1, 0] - vertices[i0, 0]
    ay = vertices[i1, 1] - vertices[i0, 1]
    az = vertices[i1, 2] - vertices[i0, 2]
    bx = vertices[i2, 0] - vertices[i0, 0]
    by = vertices[i2, 1] - vertices[i0, 1]
    bz = vertices[i2, 2] - vertices[i0, 2]
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _vertex_normals_into(vertices, triangles, out):
    out[:] = 0.0
    for t in range(triangles.shape[0]):
        i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        nx, ny, nz = face_normal(vertices, triangles, t)
        for i in (i0, i1, i2):
            out[i, 0] += nx
            out[i, 1] += ny
            out[i, 2] += nz
    for i in range(out.shape[0]):
        length = np.sqrt(out[i, 0] ** 2 + out[i, 1] ** 2 + out[i, 2] ** 2)
        if length > 0.0:
            out[i, 0] /= length
            out[i, 1] /= length
            out[i, 2] /= length


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit vertex normals: the area-weighted sum of the adjacent triangles' normals.

    Triangles are counter-clockwise seen from outside, so normals point outward.
    Vertices on no triangle get a zero normal.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    out = np.empty_like(vertices)
    _vertex_normals_into(vertices, np.ascontiguousarray(triangles, dtype=np.int32), out)
    return out


def triangle_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unnormalised triangle normals (twice the area in length), shape (T, 3)."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = v[triangles[:, 0]], v[triangles[:, 1]], v[triangles[:, 2]]
    return np.cross(b - a, c - a)
