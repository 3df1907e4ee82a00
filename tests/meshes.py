"""Small analytic meshes for renderer and geometry tests."""

from __future__ import annotations

import numpy as np


def uv_sphere(radius: float = 1.0, rows: int = 64, cols: int = 128):
    """A latitude-longitude sphere, triangles counter-clockwise seen from outside."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, rows + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, cols, endpoint=False)
    phi, theta = np.meshgrid(lat, lon, indexing="ij")
    ring = np.stack(
        [np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], axis=-1
    ).reshape(-1, 3)
    vertices = np.concatenate([[[0, -1, 0]], ring, [[0, 1, 0]]]) * radius
    n_rings = rows - 1
    idx = lambda i, j: 1 + i * cols + (j % cols)  # noqa: E731
    tris = []
    for i in range(n_rings - 1):
        for j in range(cols):
            a, b, c, d = idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)
            tris += [(a, b, c), (a, c, d)]
    top = len(vertices) - 1
    for j in range(cols):
        tris.append((0, idx(0, j + 1), idx(0, j)))
        tris.append((idx(n_rings - 1, j), idx(n_rings - 1, j + 1), top))
    return vertices.astype(np.float32), np.array(tris, dtype=np.int32)


def grid_plane(size: float, n: int = 8, z=lambda x, y: 0.0 * x):
    """An n x n-vertex square in the xy plane (side ``size``, centred), facing +z, with
    height z(x, y), per-vertex UVs u = (x / size + 1/2), v = (y / size + 1/2)."""
    s = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(s, s)
    vertices = np.stack([x.ravel(), y.ravel(), z(x, y).ravel()], axis=1)
    uv = np.stack([x.ravel() / size + 0.5, y.ravel() / size + 0.5], axis=1)
    tris = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j
            tris += [(a, b, c), (a, c, d)]
    return vertices.astype(np.float32), np.array(tris, np.int32), uv.astype(np.float32)
