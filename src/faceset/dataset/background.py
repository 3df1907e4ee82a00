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


def outline_normals(normals: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """A unit normal for every pixel of a frame (H, W, 3): the rendered head's own where it
    is ``covered``, elsewhere the normal of the nearest covered pixel (the hair, ears and neck
    beyond the model continue its outline), turning toward the camera (+z) with the distance
    d from it: w = exp(-d / r), n = w n_outline + (1 - w) z, r a fraction ``OUTLINE_REACH``
    of the frame's longer side. Which pixels are lit by these normals and which as the room
    (a wall facing the camera) is :func:`head_matte`'s share, given to :func:`relit`."""
    h, w = covered.shape
    field = np.broadcast_to(CAMERA_FACING, (h, w, 3)).copy()
    if not covered.any():
        return field
    distance, ys, xs = nearest_covered(covered)
    weight = np.exp(-distance / (OUTLINE_REACH * max(h, w)))[..., None]
    field = weight * normals[ys, xs] + (1.0 - weight) * field
    return (field / np.maximum(np.linalg.norm(field, axis=2, keepdims=True), 1e-9)).astype(
        np.float32
    )


MATTE_CONTRAST = 0.12  # RGB distance in [0, 1] units: a pixel this far from the room is the head's
ROOM_SHARE = 0.05  # of the head region (with the plate's margin): below it, a pixel is the room
MATTE_EDGE = 5  # pixels: the side of the square the head's sure pixels are eroded by
MATTE_SMOOTH = 1.0  # pixels: the Gaussian the colour matte is smoothed by


def head_matte(frame: np.ndarray, head: np.ndarray | None, region: np.ndarray) -> np.ndarray:
    """(H, W) float32: the share m of each pixel of the photo's ``frame`` (H, W, 3 float, the
    frame turned with the head) that is the head, not the room behind it: what
    :func:`relit` lights as the head. ``head`` is the pixel's share h of the head itself
    (meshing.TurnedFrame.head_share, softened; None: 1, the head's outline continued everywhere),
    ``region`` the share of the head region with the plate's margin turned the same way
    (meshing.TurnedFrame.region_share): a pixel below ``ROOM_SHARE`` of it is the room as
    photographed.

    The head's share is only as sharp as its segmentation, softened: the wall just beside the
    hair holds part of it, and lit as the head it glared in a bright rim along the outline
    under a side lamp that darkens the wall. So each pixel is also taken as a blend
    I = a F + (1 - a) B of the head's colour F and the room's B (alpha matting's compositing
    equation), B the colour of the nearest room pixel and F that of the nearest sure pixel of
    the head: h >= 0.5, at least ``MATTE_CONTRAST`` from its own B, and so still after an
    erosion by a square of ``MATTE_EDGE`` (the pixels along the outline are blends; a sure
    pixel is its own F), and a its least-squares solution,

        a = clamp((I - B) . (F - B) / |F - B|^2, 0, 1),

    1 where F and B are closer than ``MATTE_CONTRAST`` (no colour tells them apart), smoothed
    by a Gaussian of ``MATTE_SMOOTH`` pixels. The colour decides where the segmentation is
    unsure, m = h (1 - u (1 - a)) with u = 1 for h <= 1/2 and u = 4 h (1 - h) above: deep
    inside the head (h = 1) the segmentation stands (blonde hair before a busy backdrop has
    colours of both, and a per-pixel matte there mottled the hair with the wall's gain)."""
    share = np.ones(region.shape, np.float32) if head is None else head.astype(np.float32)
    room = region < ROOM_SHARE
    if not (share > 0).any() or not room.any():
        return share
    _, ys, xs = nearest_covered(room)
    behind = frame[ys, xs]
    off_room = frame - behind
    confident = (share >= 0.5) & (np.linalg.norm(off_room, axis=2) >= MATTE_CONTRAST)
    inner = cv2.erode(confident.astype(np.uint8), np.ones((MATTE_EDGE,) * 2, np.uint8)) > 0
    if not inner.any():
        return share
    _, ys, xs = nearest_covered(inner)
    apart = frame[ys, xs] - behind
    apart_sq = np.sum(apart * apart, axis=2)
    a = np.sum(off_room * apart, axis=2) / np.maximum(apart_sq, 1e-12)
    a = np.where(apart_sq < MATTE_CONTRAST**2, 1.0, np.clip(a, 0.0, 1.0)).astype(np.float32)
    a = cv2.GaussianBlur(a, (0, 0), MATTE_SMOOTH)
    unsure = np.where(share <= 0.5, 1.0, 4.0 * share * (1.0 - share))
    return (share * (1.0 - unsure * (1.0 - a))).astype(np.float32)


def relit(
    plate: np.ndarray,
    lighting: Lighting,
    photo_direction: tuple[float, float],
    normals: np.ndarray | None = None,
    photo_share: tuple[float, float, float] | None = None,
    head: np.ndarray | None = None,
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
    :func:`outline_normals`; with ``head`` (H, W) in [0, 1] (:func:`head_matte`) only that
    share of each pixel is lit at ``normals`` and the rest as the wall, the gains blended,
    gain = m gain(N) + (1 - m) gain(z): a pixel half hair, half wall reflects half of each
    light (blending the normals instead gave it a normal between the two, lit more brightly
    by a side lamp than either). A view lit from the photo's direction with the photo's split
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

    def gain(n: np.ndarray) -> np.ndarray:
        view, _ = shading_terms(n, lighting)
        photo, _ = shading_terms(n, at_photo)
        return view / np.maximum(photo, 1e-6)

    wall = gain(CAMERA_FACING[None])
    if normals is None:
        return np.clip(plate * wall.astype(np.float32), 0.0, 1.0)
    lit = gain(normals.reshape(-1, 3)).reshape(plate.shape)
    if head is not None:
        m = head[..., None]
        lit = m * lit + (1.0 - m) * wall
    return np.clip(plate * lit.astype(np.float32), 0.0, 1.0)
