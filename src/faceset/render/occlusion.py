"""Triangle order for occlusion culling (``raster.rasterize_into``).

A head mesh holds parts that the skin hides most of the time: ICT's mouth socket, gums,
tongue and teeth behind closed lips, the eye sockets and the backs of the eyeballs, a third
of its triangles at 128 pixels. Drawn after the skin, in spatially compact runs, each run is
skipped when a bounding-box test against the z-buffer proves it hidden; what the image shows
does not change (an open mouth draws its teeth). The order: the outer triangles first, as
they were, then the inner ones along a Morton (Z-order) curve of their centroids, so that
consecutive triangles are neighbours in space and a run's bounding box stays small.
"""

from __future__ import annotations

import numpy as np

MORTON_BITS = 10  # per axis


def morton_codes(points: np.ndarray) -> np.ndarray:
    """Z-order codes (N,) of 3D points: the bits of their quantised x, y, z interleaved."""
    lo = points.min(axis=0)
    extent = max(float(np.ptp(points, axis=0).max()), 1e-12)
    q = np.clip(
        ((points - lo) / extent * (2**MORTON_BITS - 1)).astype(np.int64), 0, 2**MORTON_BITS - 1
    )
    codes = np.zeros(len(points), dtype=np.int64)
    for bit in range(MORTON_BITS):
        for axis in range(3):
            codes |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return codes


def occlusion_order(
    vertices: np.ndarray, triangles: np.ndarray, inner: np.ndarray
) -> tuple[np.ndarray, int]:
    """(order, occluders): a permutation of the triangles, outer ones first, and how many
    outer triangles there are (``make_renderer(triangles[order], ..., occluders=...)``)."""
    inner = np.asarray(inner, dtype=bool)
    outer = np.flatnonzero(~inner)
    hidden = np.flatnonzero(inner)
    if len(hidden):
        centroids = np.asarray(vertices, np.float64)[triangles[hidden]].mean(axis=1)
        hidden = hidden[np.argsort(morton_codes(centroids), kind="stable")]
    return np.concatenate([outer, hidden]), len(outer)
