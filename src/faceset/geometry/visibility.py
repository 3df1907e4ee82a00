"""Which vertices a camera sees, and the occluding contour (silhouette) of a posed mesh."""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS
from ..scene import Camera
from .normals import face_normal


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


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _contour_mask(world, triangles, edges, faces, perspective, camera_distance, include_border):
    """Per vertex: does it lie on a contour edge (one face toward the camera, one away)?"""
    facing = np.empty(triangles.shape[0], dtype=np.bool_)
    for t in range(triangles.shape[0]):
        i0, i1, i2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        nx, ny, nz = face_normal(world, triangles, t)
        if perspective:  # toward the camera at (0, 0, D) from the centroid
            vx = -(world[i0, 0] + world[i1, 0] + world[i2, 0]) / 3.0
            vy = -(world[i0, 1] + world[i1, 1] + world[i2, 1]) / 3.0
            vz = camera_distance - (world[i0, 2] + world[i1, 2] + world[i2, 2]) / 3.0
            facing[t] = nx * vx + ny * vy + nz * vz > 0.0
        else:
            facing[t] = nz > 0.0
    on_contour = np.zeros(world.shape[0], dtype=np.bool_)
    for e in range(edges.shape[0]):
        first, second = faces[e, 0], faces[e, 1]
        border = second < 0
        if (border and include_border and facing[first]) or (
            not border and facing[first] != facing[second]
        ):
            on_contour[edges[e, 0]] = True
            on_contour[edges[e, 1]] = True
    return on_contour


def silhouette_vertices(
    world: np.ndarray,
    triangles: np.ndarray,
    camera: Camera,
    adjacency: tuple[np.ndarray, np.ndarray] | None = None,
    include_border: bool = False,
) -> np.ndarray:
    """Indices (ascending) of the vertices on the occluding contour of a posed mesh.

    A contour edge joins a triangle facing the camera and one facing away (the sign of
    n . v, with v toward the camera: +z for the parallel projections, toward (0, 0, D) for
    perspective). With ``include_border`` the open borders of front-facing triangles count too.
    """
    edges, faces = adjacency if adjacency is not None else edge_adjacency(triangles)
    on_contour = _contour_mask(
        np.ascontiguousarray(world, dtype=np.float64),
        np.ascontiguousarray(triangles),
        edges,
        faces,
        camera.projection == "perspective",
        float(camera.distance),
        include_border,
    )
    return np.flatnonzero(on_contour)
