"""A texture atlas over a model's UV charts, and the texel -> surface correspondence.

ICT-FaceKit lays its parts out in UDIM tiles (the face in u in [0, 1], the head and neck in
[1, 2], gums and teeth further right) but gives the eyeballs their own texture: their charts
also span [0, 1], on top of the face, and the two eyeballs (and the layers of each) lie on
top of each other. One texel cannot show two surface points, so the atlas packs the charts
(texture islands, ``render.lod.texture_charts``) into tiles without overlap: each chart goes
to its own UDIM tile k = floor(u), on the first layer of that tile whose charts it does not
overlap (footprints rasterised at ``CHECK_SIZE`` px a tile; a chart overlaps a layer when
they share more than ``OVERLAP`` of its footprint and more than ``BORDER_PIXELS`` pixels:
charts touching along a seam, or folding over a few texels, do not).
Each used (tile, layer) becomes one S x S tile of the atlas, side by side: the first layers
in UDIM order, then the further layers, so that a model whose charts do not overlap keeps its
UDIM layout (u_atlas = (u - k + slot) / n_slots, v unchanged).

Each texel (row, col) of the atlas is assigned the triangle whose UV footprint covers its
centre, with barycentrics, by rasterising the packed UV layout (the renderer's rasterizer,
in texture space); from those the texel's surface point on any instance of the mesh follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.morphable import MorphableModel
from ..render.lod import texture_charts
from ..render.raster import rasterize

CHECK_SIZE = 128  # px a tile for the chart overlap test
OVERLAP = 0.02  # fraction of a chart's footprint it may share with a layer (borders, folds)
BORDER_PIXELS = 4  # shared footprint pixels always tolerated (charts touching along a seam)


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


def _raster_corners(corner_uv: np.ndarray, height: int, width: int):
    """Rasterise triangles given by their corners' texture coordinates (T, 3, 2) in [0, 1]
    onto an (height, width) grid: texel (row, col) at u = col / (W - 1), v = 1 - row / (H - 1)
    (``render.texture``)."""
    xy = np.stack(
        [corner_uv[..., 0] * (width - 1), (1.0 - corner_uv[..., 1]) * (height - 1)], axis=-1
    ).reshape(-1, 2)
    triangles = np.arange(len(xy)).reshape(-1, 3)
    return rasterize(xy, np.zeros(len(xy)), triangles, height, width)


def pack_charts(triangles: np.ndarray, corner_uv: np.ndarray) -> tuple[np.ndarray, int]:
    """The shift in tiles of each triangle's u, (T,) int, and the number of atlas slots: a
    chart of UDIM tile k placed in slot i moves by i - k (module docstring)."""
    charts = texture_charts(triangles, corner_uv)
    n_charts = charts.max() + 1 if len(charts) else 0
    low = np.full(n_charts, np.inf)
    np.minimum.at(low, charts, corner_uv[..., 0].min(axis=1))
    udim = np.maximum(np.floor(low + 1e-6), 0).astype(int)
    layers: dict[tuple[int, int], np.ndarray] = {}
    chart_key = {}
    for chart in range(n_charts):  # in order of the charts' labels (of their first triangles)
        members = np.flatnonzero(charts == chart)
        local = corner_uv[members].astype(np.float64)
        local[..., 0] -= udim[chart]
        footprint = _raster_corners(local, CHECK_SIZE, CHECK_SIZE).mask
        layer = 0
        while (udim[chart], layer) in layers:
            shared = int((layers[udim[chart], layer] & footprint).sum())
            if shared <= max(BORDER_PIXELS, OVERLAP * footprint.sum()):
                break
            layer += 1
        key = (udim[chart], layer)
        layers[key] = layers.get(key, np.zeros_like(footprint)) | footprint
        chart_key[chart] = key
    order = sorted(layers, key=lambda k: (k[1], k[0]))  # first layers first, in UDIM order
    if order and all(k[1] == 0 for k in order):
        # no overlap: keep the UDIM layout itself, empty tiles included
        order = [(k, 0) for k in range(max(k for k, _ in order) + 1)]
    slot_of = {key: i for i, key in enumerate(order)}
    shift = np.array([slot_of[chart_key[c]] - udim[c] for c in charts], dtype=int)
    return shift, max(1, len(order))


def texel_map(model: MorphableModel, size: int = 512) -> TexelMap:
    """Rasterise the model's UV charts, packed without overlap, into ``size``-pixel tiles."""
    if model.uv is None:
        raise ValueError(f"model {model.name} has no texture coordinates")
    uv = model.uv.astype(np.float64)[model.triangle_uv]  # (T, 3, 2)
    shift, tiles = pack_charts(model.triangles, uv)
    corner_uv = uv.copy()
    corner_uv[..., 0] = (uv[..., 0] + shift[:, None]) / tiles
    raster = _raster_corners(corner_uv, size, size * tiles)
    return TexelMap(size, tiles, raster.triangle, raster.barycentric, corner_uv.astype(np.float32))
