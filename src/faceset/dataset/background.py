"""What lies behind the rendered head: the photo's own background with the original head
removed (the face asset's plate), the photo's frame as it is (``original``: at the photo's
pose the render covers the face and the photo's hair, ears and neck stay round it; at other
poses they turn with the head, the frame meshed on it: dataset/meshing.py), a solid colour,
a random colour per image, or an image from a folder per image
(chosen and cropped from the image's own random stream); the photo's frame optionally relit
with each view's light (``relit``: the plate as a wall facing the camera, the original's head
beyond the model by the normals of the rendered outline)."""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np

from ..errors import FacesetError
from ..image.io import read_image
from ..render.shading import shading_terms
from ..scene import Lighting

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")


def folder_images(folder: str | Path) -> tuple[str, ...]:
    """The image files of a background folder, sorted (so a seed picks the same ones)."""
    paths = sorted(str(p) for p in Path(folder).rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise FacesetError(f"background folder {folder} holds no images")
    return tuple(paths)


@functools.lru_cache(maxsize=64)
def _folder_image(path: str, shape: tuple[int, int]) -> np.ndarray:
    """A background image scaled so that it just covers ``shape`` (height, width) (float32)."""
    image = read_image(path).astype(np.float32) / 255.0
    h, w = image.shape[:2]
    s = max(shape[0] / h, shape[1] / w)
    return cv2.resize(
        image,
        (max(shape[1], round(w * s)), max(shape[0], round(h * s))),
        interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR,
    )


def removed_region(plate: np.ndarray, original: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of the photo's frame that the head-removed ``plate`` filled (the
    head region grown by the plate's margin: dataset/asset.py), where it differs from the
    frame as it is (``original``, the same crop); closed by 3 x 3 so that a filled pixel that
    happens to equal the photo's counts too. Both uint8 (H, W, 3) of the same shape."""
    changed = np.any(np.asarray(plate) != np.asarray(original), axis=2).astype(np.uint8)
    return cv2.morphologyEx(changed, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)).astype(bool)


def head_core(removed: np.ndarray) -> np.ndarray:
    """(H, W) bool: the head region itself within the ``removed`` mask (:func:`removed_region`,
    the plate's size), the plate's margin taken off again (eroded by the square it grew by):
    the room just beside the head that the plate also filled is not the head."""
    from .asset import plate_margin

    side = plate_margin((removed.shape[1], removed.shape[0]))
    kernel = np.ones((side, side), np.uint8)
    return cv2.erode(removed.astype(np.uint8), kernel, borderType=cv2.BORDER_REPLICATE) > 0


def background(
    kind: str,
    shape: tuple[int, int],
    rng: np.random.Generator | None,
    plate: np.ndarray | None,
    colour=(0.5, 0.5, 0.5),
    images: tuple[str, ...] = (),
) -> np.ndarray:
    """A (height, width, 3) float32 background of one image of ``shape`` (height, width)."""
    if kind in ("photo", "original"):
        return plate
    if kind == "colour":
        return np.broadcast_to(np.asarray(colour, np.float32), (*shape, 3))
    if kind == "random":
        return np.broadcast_to(rng.uniform(0.0, 1.0, 3).astype(np.float32), (*shape, 3))
    if kind == "folder":
        image = _folder_image(images[int(rng.integers(len(images)))], shape)
        y = int(rng.integers(image.shape[0] - shape[0] + 1))
        x = int(rng.integers(image.shape[1] - shape[1] + 1))
        return image[y : y + shape[0], x : x + shape[1]]
    raise ValueError(f"unknown background {kind!r}")


def nearest_covered(covered: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every pixel of a (H, W) mask: its distance to the nearest ``covered`` pixel and
    that pixel's row and column (a covered pixel is its own nearest). ``covered`` must hold
    at least one pixel."""
    distance, label = cv2.distanceTransformWithLabels(
        (~covered).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    ys, xs = np.nonzero(covered)  # the labels number the covered pixels in scan order
    return distance, ys[label - 1], xs[label - 1]


CAMERA_FACING = np.float32([0.0, 0.0, 1.0])
OUTLINE_REACH = 0.15  # of the frame's longer side: how far the head's outline normals reach


def outline_normals(
    normals: np.ndarray, covered: np.ndarray, head: np.ndarray | None = None
) -> np.ndarray:
    """A unit normal for every pixel of a frame (H, W, 3): the rendered head's own where it
    is ``covered``, elsewhere the normal of the nearest covered pixel (the hair, ears and neck
    beyond the model continue its outline), turning toward the camera (+z, the room behind)
    with the distance d from it: w = exp(-d / r) h, n = w n_outline + (1 - w) z, r a fraction
    ``OUTLINE_REACH`` of the frame's longer side and h (H, W) the pixel's share of the photo's
    head region (``head``, meshing.ImageMesh.head_at; None: 1). The room beside the head is a
    wall facing the camera: given the outline's normals, which swing round the head, a side
    light drew bright and dark rays across a plain backdrop."""
    h, w = covered.shape
    field = np.broadcast_to(CAMERA_FACING, (h, w, 3)).copy()
    if not covered.any():
        return field
    distance, ys, xs = nearest_covered(covered)
    nearest = normals[ys, xs]
    weight = np.exp(-distance / (OUTLINE_REACH * max(h, w)))
    if head is not None:
        weight = np.where(covered, 1.0, weight * head)
    weight = weight[..., None]
    field = weight * nearest + (1.0 - weight) * field
    return (field / np.maximum(np.linalg.norm(field, axis=2, keepdims=True), 1e-9)).astype(
        np.float32
    )


def relit(
    plate: np.ndarray,
    lighting: Lighting,
    photo_direction: tuple[float, float],
    normals: np.ndarray | None = None,
    photo_share: tuple[float, float, float] | None = None,
) -> np.ndarray:
    """The photo's frame (``plate``: head removed or not) relit by a view's ``lighting``: per
    pixel and channel, times the diffuse factor of eq 3.7 at its normal N under the view's
    lamp over the same under that lamp at the photo's own light direction,

        gain_c = (I_a,c + I_dir,c max(L . N, 0)) / (I_a,c + I_dir,c max(L_photo . N, 0)),

    since the photo is what the scene's lamps gave from there. ``photo_share`` (per channel,
    None: the view's own split) is the ambient share of the light that lit the photo: the
    denominator's lamps then hold the view's total strength T_c = I_a,c + I_dir,c divided as
    the photo's, I_a,c = s_c T_c and I_dir,c = (1 - s_c) T_c. A view lit by a harder lamp
    than the photo's (chunk.LAMP_AMBIENT_SHARE against the fitted split) would otherwise
    divide by its own small ambient where the photo's light grazed the frame and multiply it
    several times over (hair at the head's side glaring under a side lamp).
    N is the camera axis (a wall facing the camera) or per pixel ``normals`` (H, W, 3), e.g.
    :func:`outline_normals`. A view lit from the photo's direction with the photo's split
    keeps the frame; one lit from the side darkens what faces away from it toward the
    ambient share and brightens what faces it. Clipped to [0, 1]."""
    lamp, *others = lighting.lights
    azimuth, elevation = photo_direction
    at_photo_lamp = lamp.replace(azimuth=azimuth, elevation=elevation)
    at_photo = lighting.replace(lights=(at_photo_lamp, *others))
    if photo_share is not None:
        total = np.add(lighting.ambient, lamp.intensity)
        share = np.asarray(photo_share, np.float64)
        at_photo = lighting.replace(
            ambient=tuple(float(t) for t in share * total),
            lights=(
                at_photo_lamp.replace(intensity=tuple(float(t) for t in (1 - share) * total)),
                *others,
            ),
        )
    n = CAMERA_FACING[None] if normals is None else normals.reshape(-1, 3)
    view, _ = shading_terms(n, lighting)
    photo, _ = shading_terms(n, at_photo)
    gain = view / np.maximum(photo, 1e-6)
    if normals is not None:
        gain = gain.reshape(plate.shape)
    return np.clip(plate * gain.astype(np.float32), 0.0, 1.0)
