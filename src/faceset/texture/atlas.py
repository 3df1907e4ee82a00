"""A texture atlas over a model's UV tiles, and the texel -> surface correspondence.

ICT-FaceKit lays its parts out in UDIM tiles (the face in u in [0, 1], the head and neck in
[1, 2], eyes, teeth and mouth further right). The atlas puts tile k at columns
[k S, (k + 1) S) of one image, S pixels square, so u_atlas = u / n_tiles and v stays.

Each texel (row, col) of the atlas is assigned the triangle whose UV footprint covers its
centre, with barycentrics, by rasterising the UV mesh (the renderer's rasterizer, in texture
space); from those the texel's surface point on any instance of the mesh follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.morphable import MorphableModel
from ..render.raster import rasterize


@dataclass(frozen=True)
class TexelMap:
    """Which surface point each texel of an atlas shows."""

    size: int  # tile side S in pixels
    tiles: int
    triangle: np.ndarray  # (S, S * tiles) int32, -1 where no triangle covers the texel
    barycentric: np.ndarray  # (S, S * tiles, 3) float32
    corner_uv: np.ndarray  # (T, 3, 2) atlas texture coordinates in [0, 1] for the renderer

    @property
    def shape(self) -> tuple[int, int]:
        return self.triangle.shape

    @property
    def covered(self) -> np.ndarray:
        return self.triangle >= 0

    def surface_points(self, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
        """(H, W, 3) positions of the covered texels on a mesh instance (NaN elsewhere)."""
        out = np.full(self.shape + (3,), np.nan, dtype=np.float32)
        rows, cols = np.nonzero(self.covered)
        t = self.triangle[rows, cols]
        corners = vertices[triangles[t]]  # (M, 3, 3)
        out[rows, cols] = np.einsum("mk,mkc->mc", self.barycentric[rows, cols], corners)
        return out


def texel_map(model: MorphableModel, size: int = 512) -> TexelMap:
    """Rasterise the model's UV layout into an atlas of ``size``-pixel tiles."""
    if model.uv is None:
        raise ValueError(f"model {model.name} has no texture coordinates")
    uv = model.uv.astype(np.float64)
    used = np.unique(model.triangle_uv)
    tiles = max(1, int(np.ceil(uv[used, 0].max() - 1e-6))) if len(used) else 1
    corner_uv = uv[model.triangle_uv].copy()
    corner_uv[..., 0] /= tiles
    width = size * tiles
    # texel (row, col) centre sits at u = col / (W - 1), v = 1 - row / (H - 1) (texture.py)
    xy = np.stack([uv[:, 0] / tiles * (width - 1), (1.0 - uv[:, 1]) * (size - 1)], axis=1)
    raster = rasterize(xy, np.zeros(len(uv)), model.triangle_uv, size, width)
    return TexelMap(size, tiles, raster.triangle, raster.barycentric, corner_uv.astype(np.float32))
