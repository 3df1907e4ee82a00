"""The copy of the photo a texture is sampled from: the photo shrunk by a whole factor k to
the resolution the texture's atlas can hold.

A texel of the atlas covers sqrt(P / A) photo pixels across on a triangle of the fitted face,
with P the triangle's photo area (pixels^2) and A its atlas area (texels^2); the density of
the photo is its median over the triangles facing the camera, weighted by P (where most of
the photo's face pixels are: the face and head, not the eyeballs' or teeth's tiles, which the
atlas lays out larger than the photo shows them). Each texel takes one bicubic sample of
the photo, so detail much finer than a texel reaches the texture only as aliasing, while every
photo-sized array of the texture step (the float photo, the z-buffer, triangle ids and
barycentrics, the person and head masks) grows with the photo's pixels. So the texture is
sampled from the photo box-averaged by

    k = max(1, floor(density / PIXELS_PER_TEXEL))

(each k x k block of pixels one pixel of the copy, which keeps at least ``PIXELS_PER_TEXEL``
pixels a texel), with the camera of that copy (``ImageWindow``: focal f / k, principal point
(c + 0.5) / k - 0.5) and the landmarks mapped the same way. A photo with fewer than twice
``PIXELS_PER_TEXEL`` pixels a texel is used as it is (k = 1). What the copy costs the
texture, measured: docs/benchmarks.md.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from ..geometry.projection import view
from ..geometry.window import ImageWindow
from ..model.morphable import MorphableModel
from ..scene import Scene

# photo pixels across a texel that the shrunk copy keeps at least
PIXELS_PER_TEXEL = 2.0


def pixels_per_texel(
    model: MorphableModel, vertices: np.ndarray, scene: Scene, corner_uv: np.ndarray, shape
) -> float:
    """Photo pixels across one texel where the photo shows the face: the median, weighted by
    photo area, of sqrt(P / A) over the triangles of the fitted ``vertices`` (full model) that
    face the camera of ``scene`` (P the triangle's photo area, A its area in an atlas of
    ``shape`` (rows, columns) with ``corner_uv`` (T, 3, 2) of the model's surfaces); 0 where
    none does."""
    surfaces = model.surfaces()
    xy = view(vertices[model.surface_indices()], scene.pose, scene.camera).xy
    photo_area = -_signed_area(xy[surfaces.triangles].astype(np.float64))
    rows, cols = shape
    atlas_area = np.abs(_signed_area(np.asarray(corner_uv, np.float64) * (cols, rows)))
    front = (photo_area > 0) & (atlas_area > 0)
    if not front.any():
        return 0.0
    density = np.sqrt(photo_area[front] / atlas_area[front])
    order = np.argsort(density)
    weight = np.cumsum(photo_area[front][order])
    return float(density[order][np.searchsorted(weight, 0.5 * weight[-1])])


def _signed_area(corners: np.ndarray) -> np.ndarray:
    """Signed areas (T,) of triangles (T, 3, 2), ((b - a) x (c - a)) / 2: the rasterizer's
    sign (raster.py), negative for a triangle whose front faces the camera of a y-down
    image."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    return 0.5 * (
        (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    )


def texture_factor(density: float) -> int:
    """The whole factor k the photo is shrunk by for a texel ``density`` (photo pixels a
    texel): the largest that keeps ``PIXELS_PER_TEXEL``, at least 1 (also for a density that
    is not a finite number)."""
    if not np.isfinite(density):
        return 1
    return max(1, int(np.floor(density / PIXELS_PER_TEXEL)))


def shrunk(
    photo: np.ndarray, scene: Scene, landmarks: np.ndarray, factor: int
) -> tuple[np.ndarray, Scene, np.ndarray]:
    """The photo box-averaged by the whole ``factor`` (less its last rows and columns past a
    multiple of it, fewer than ``factor``: each pixel of the copy the mean of a whole block),
    the scene with the copy's camera and the landmarks (N, 2) in the copy's pixels; all three
    as given for a factor of 1."""
    if factor <= 1:
        return photo, scene, landmarks
    height, width = photo.shape[:2]
    k = int(factor)
    window = ImageWindow(0, 0, max(k, width - width % k), max(k, height - height % k), 1.0 / k)
    return (
        window.photo(photo),
        scene.replace(camera=window.camera(scene.camera)),
        window.points(landmarks),
    )


def glasses_in_photo(glasses, factor: int, shape: tuple[int, int]):
    """What ``find_glasses`` found on the copy shrunk by ``factor`` (texture/glasses.py's
    ``Glasses``, or None), in the pixels of the photo of ``shape`` (height, width): the outlines
    mapped back (x = (x' + 0.5) k - 0.5), the frame mask enlarged by nearest neighbour (each
    pixel of the copy its block; the trimmed last rows and columns not frame)."""
    if glasses is None or factor <= 1:
        return glasses
    k = int(factor)
    height, width = shape
    small = glasses.mask.astype(np.uint8)
    big = cv2.resize(
        small, (small.shape[1] * k, small.shape[0] * k), interpolation=cv2.INTER_NEAREST
    )
    mask = np.zeros((height, width), bool)
    mask[: big.shape[0], : big.shape[1]] = big[:height, :width].astype(bool)

    def back(points):
        return None if points is None else (np.asarray(points, float) + 0.5) * k - 0.5

    return replace(
        glasses,
        mask=mask,
        lenses=tuple(back(lens) for lens in glasses.lenses),
        bridge=back(glasses.bridge),
    )
