"""Which vertices a camera sees, and the occluding contour (silhouette) of a posed mesh."""

from __future__ import annotations

import numpy as np

from ..scene import Camera
from .normals import triangle_normals


def vertex_visibility(
    xy: np.ndarray, depth: np.ndarray, depth_buffer: np.ndarray, tolerance: float = 0.05
) -> np.ndarray:
    """True where a vertex is not hidden: its depth is within ``tolerance`` (in the depth
    unit, cm) of the z-buffer at its (rounded) pixel. Off-image vertices are not visible."""
    h, w = depth_buffer.shape
    col = np.rint(xy[:, 0]).astype(np.int64)
    row = np.rint(xy[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    visible = np.zeros(len(xy), dtype=bool)
    buffered = depth_buffer[row[inside], col[inside]]
    visible[inside] = depth[inside] <= buffered + tolerance
    return visible


def edge_adjacency(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) and the two triangles on each (E, 2), -1 on a border.

    An edge shared by more than two triangles (non-manifold) keeps its first two.
    """
    t = np.asarray(triangles, dtype=np.int64)
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    owner = np.tile(np.arange(len(t)), 3)
    edges.sort(axis=1)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    first = np.ones(len(edges), dtype=bool)
    first[1:] = np.any(edges[1:] != edges[:-1], axis=1)
    start = np.flatnonzero(first)
    count = np.diff(np.append(start, len(edges)))
    faces = np.full((len(start), 2), -1, dtype=np.int64)
    faces[:, 0] = owner[start]
    second = count > 1
    faces[second, 1] = owner[start[second] + 1]
    return edges[start], faces


def silhouette_vertices(
    world: np.ndarray,
    triangles: np.ndarray,
    camera: Camera,
    adjacency: tuple[np.ndarray, np.ndarray] | None = None,
    include_border: bool = False,
) -> np.ndarray:
    """Indices of the vertices on the occluding contour of a posed mesh.

    A contour edge joins a triangle facing the camera and one facing away (the sign of
    n . v, with v toward the camera: +z for the parallel projections, toward (0, 0, D) for
    perspective). With ``include_border`` the open borders of front-facing triangles count too.
    """
    edges, faces = adjacency if adjacency is not None else edge_adjacency(triangles)
    normals = triangle_normals(world, triangles)
    if camera.projection == "perspective":
        centroid = np.asarray(world, dtype=np.float64)[triangles].mean(axis=1)
        to_camera = np.array([0.0, 0.0, camera.distance]) - centroid
        facing = np.einsum("ij,ij->i", normals, to_camera) > 0
    else:
        facing = normals[:, 2] > 0
    a = facing[faces[:, 0]]
    has_second = faces[:, 1] >= 0
    b = np.where(has_second, facing[np.maximum(faces[:, 1], 0)], False)
    contour = has_second & (a != b)
    if include_border:
        contour |= ~has_second & a
    return np.unique(edges[contour])
