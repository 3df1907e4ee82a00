"""Wavefront OBJ reading and writing (vertices, texture coordinates, polygons, materials)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import ModelFormatError


@dataclass(frozen=True)
class ObjMesh:
    """An OBJ file's content; polygons are padded to 4 corners (a triangle repeats its last)."""

    vertices: np.ndarray  # (N, 3) float32
    uv: np.ndarray  # (U, 2) float32, maybe empty
    polygons: np.ndarray  # (P, 4) int32 vertex indices
    polygon_uv: np.ndarray | None  # (P, 4) int32 uv indices, or None without vt


def read_obj(path: str | os.PathLike, vertices_only: bool = False) -> ObjMesh:
    """Read an OBJ file of triangles and quads (1-based, optionally negative, indices).

    ``vertices_only`` skips the faces (morph targets share the neutral mesh's topology).
    """
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise ModelFormatError(f"cannot read {path}: {exc.strerror or exc}") from None
    v_rows, vt_rows, f_rows, f_lines = [], [], [], []
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("v "):
            v_rows.append(line[2:])
        elif line.startswith("vt "):
            vt_rows.append(line[3:])
        elif line.startswith("f ") and not vertices_only:
            f_rows.append(line[2:].split())
            f_lines.append(number)
    if not v_rows:
        raise ModelFormatError(f"{path} has no vertices")
    try:
        vertices = np.array([r.split()[:3] for r in v_rows], dtype=np.float32).reshape(-1, 3)
        uv = np.array([r.split()[:2] for r in vt_rows], dtype=np.float32).reshape(-1, 2)
    except ValueError:
        raise ModelFormatError(f"{path}: malformed vertex line") from None
    if not (np.isfinite(vertices).all() and np.isfinite(uv).all()):
        raise ModelFormatError(f"{path}: a vertex or texture coordinate is NaN or infinite")
    n, n_uv = len(vertices), len(uv)
    polygons = np.zeros((len(f_rows), 4), dtype=np.int64)
    polygon_uv = np.zeros((len(f_rows), 4), dtype=np.int64) if n_uv else None
    for i, corners in enumerate(f_rows):
        if len(corners) not in (3, 4):
            raise ModelFormatError(
                f"{path} line {f_lines[i]}: only triangles and quads are supported"
            )
        parts = [c.split("/") for c in corners]
        if len(parts) == 3:
            parts.append(parts[2])
        try:
            for k, p in enumerate(parts):
                vi = int(p[0])
                polygons[i, k] = vi - 1 if vi > 0 else n + vi
                if polygon_uv is not None:
                    ti = int(p[1]) if len(p) > 1 and p[1] else vi
                    polygon_uv[i, k] = ti - 1 if ti > 0 else n_uv + ti
        except (ValueError, OverflowError):
            raise ModelFormatError(
                f"{path} line {f_lines[i]}: a face corner must be v, v/vt or v/vt/vn "
                f"(whole numbers), got {' '.join(corners)[:60]!r}"
            ) from None
    if len(polygons) and (polygons.min() < 0 or polygons.max() >= n):
        raise ModelFormatError(f"{path}: a face refers to a missing vertex")
    if (
        polygon_uv is not None
        and len(polygon_uv)
        and (polygon_uv.min() < 0 or polygon_uv.max() >= n_uv)
    ):
        raise ModelFormatError(f"{path}: a face refers to a missing texture coordinate")
    return ObjMesh(
        vertices=vertices,
        uv=uv,
        polygons=polygons.astype(np.int32),
        polygon_uv=None if polygon_uv is None else polygon_uv.astype(np.int32),
    )


def write_obj(
    path: str | os.PathLike,
    vertices: np.ndarray,
    triangles: np.ndarray,
    uv: np.ndarray | None = None,
    triangle_uv: np.ndarray | None = None,
    material_library: str | None = None,
    material: str | None = None,
) -> Path:
    """Write a triangle mesh as OBJ (atomically), with texture coordinates if given."""
    path = Path(path)
    parts = [f"mtllib {material_library}\n"] if material_library else []
    parts.append(_rows("v %.6f %.6f %.6f\n", np.asarray(vertices, dtype=float)))
    if uv is not None:
        parts.append(_rows("vt %.6f %.6f\n", np.asarray(uv, dtype=float)))
    if material:
        parts.append(f"usemtl {material}\n")
    t = np.asarray(triangles, dtype=np.int64) + 1
    if uv is not None:
        tu = np.asarray(triangle_uv, dtype=np.int64) + 1
        corners = np.stack([t, tu], axis=2).reshape(len(t), 6)  # a, ua, b, ub, c, uc
        parts.append(_rows("f %d/%d %d/%d %d/%d\n", corners))
    else:
        parts.append(_rows("f %d %d %d\n", t))
    with atomic_path(path) as tmp:
        tmp.write_text("".join(parts))
    return path


def _rows(line_format: str, rows: np.ndarray) -> str:
    """``line_format`` filled with each row of ``rows`` in turn (one format call for all)."""
    return (line_format * len(rows)) % tuple(rows.ravel().tolist())
