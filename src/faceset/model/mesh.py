"""Polygon-mesh helpers shared by the model loaders: triangulation and orientation."""

from __future__ import annotations

import numpy as np


def triangulate(
    polygons: np.ndarray, is_quad: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Split padded polygons (P, 4) into triangles.

    A quad (a, b, c, d) becomes (a, b, c) and (a, c, d); a triangle is stored as a quad whose
    last index repeats (d == c) and stays one triangle. Returns the triangles (T, 3) and, for
    each, the index of its polygon. Pass the vertex polygons' ``is_quad`` (d != c) to split
    per-corner attributes (UV indices) exactly like the vertex polygons.
    """
    polygons = np.asarray(polygons, dtype=np.int64)
    if polygons.shape[1] == 3:
        return polygons.astype(np.int32), np.arange(len(polygons))
    first = polygons[:, [0, 1, 2]]
    if is_quad is None:
        is_quad = polygons[:, 3] != polygons[:, 2]
    second = polygons[is_quad][:, [0, 2, 3]]
    triangles = np.concatenate([first, second])
    source = np.concatenate([np.arange(len(polygons)), np.flatnonzero(is_quad)])
    order = np.argsort(source, kind="stable")
    return triangles[order].astype(np.int32), source[order]


def pad_triangles(triangles: np.ndarray) -> np.ndarray:
    """Triangles (T, 3) as padded polygons (T, 4) with the last index repeated."""
    t = np.asarray(triangles, dtype=np.int32)
    return np.concatenate([t, t[:, 2:3]], axis=1)


def orient_outward(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Triangles with the winding that makes most normals point away from the centroid.

    Loaders use it for models whose files wind triangles clockwise (the renderer's back-face
    culling and the normals assume counter-clockwise seen from outside).
    """
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = v[triangles[:, 0]], v[triangles[:, 1]], v[triangles[:, 2]]
    normals = np.cross(b - a, c - a)
    outward = np.einsum("ij,ij->i", normals, (a + b + c) / 3 - v.mean(axis=0))
    if np.sum(np.sign(outward)) < 0:
        return np.ascontiguousarray(triangles[:, [0, 2, 1]])
    return triangles
