"""What lies behind the rendered head: the photo's own background with the original head
removed (the face asset's plate), the photo's frame as it is (``original``: for views at the
photo's pose, where the render covers the face and the photo's hair, ears and neck stay
round it), a solid colour, a random colour per image, or an image from a folder per image
(chosen and cropped from the image's own random stream); the photo's frame optionally relit
with each view's light (``relit``)."""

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
    return cv2.resize(image, (max(shape[1], round(w * s)), max(shape[0], round(h * s))),
                      interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)  # fmt: skip


def background(kind: str, shape: tuple[int, int], rng: np.random.Generator | None,
               plate: np.ndarray | None, colour=(0.5, 0.5, 0.5),
               images: tuple[str, ...] = ()) -> np.ndarray:  # fmt: skip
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


CAMERA_FACING = np.float32([[0.0, 0.0, 1.0]])


def relit(plate: np.ndarray, photo_lighting: Lighting, view_lighting: Lighting) -> np.ndarray:
    """The photo's frame (``plate``: head removed or not) as a wall facing the camera, lit
    by the view's lamps instead of the photo's: per channel, times the diffuse factor of eq
    3.7 at N = +z under the view's light over the same under the photo's fitted light,

        gain_c = (I_a,c + sum I_dir,c max(L . N, 0))_view / (...)_photo,

    so a view lit from the photo's own direction keeps the plate, and one lit from the side
    (L . N = cos a cos e) darkens it toward the ambient share, as a lamp moved round a head
    leaves the room behind it in the dark. Clipped to [0, 1]."""
    view, _ = shading_terms(CAMERA_FACING, view_lighting)
    photo, _ = shading_terms(CAMERA_FACING, photo_lighting)
    gain = view[0] / np.maximum(photo[0], 1e-6)
    return np.clip(plate * gain.astype(np.float32), 0.0, 1.0)
