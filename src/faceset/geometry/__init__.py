"""Rotations, camera projections, normals, visibility and silhouettes (DESIGN.md signs)."""

from .normals import triangle_normals, vertex_normals
from .projection import Projected, default_focal, intrinsics, project, view
from .rotation import angles_from_matrix, rotation_matrix
from .visibility import edge_adjacency, silhouette_vertices, vertex_visibility

__all__ = [
    "Projected",
    "angles_from_matrix",
    "default_focal",
    "edge_adjacency",
    "intrinsics",
    "project",
    "rotation_matrix",
    "silhouette_vertices",
    "triangle_normals",
    "vertex_normals",
    "vertex_visibility",
    "view",
]
