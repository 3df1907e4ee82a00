"""Anti-aliasing by supersampling, and alpha compositing over a background."""

from __future__ import annotations

import cv2
import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _box_mean_into(image, factor, out):
    """out[r, c] = the mean of image's factor x factor block at (r, c), summed in float64."""
    inv = 1.0 / (factor * factor)
    for row in range(out.shape[0]):
        for col in range(out.shape[1]):
            for k in range(out.shape[2]):
                total = 0.0
                for i in range(factor):
                    for j in range(factor):
                        total += image[row * factor + i, col * factor + j, k]
                out[row, col, k] = total * inv


def downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter an (H*f, W*f, ...) array down to (H, W, ...): the mean of each f x f block
    (float32; one numba pass, since the dataset filters every image)."""
    if factor == 1:
        return image
    h, w = image.shape[0] // factor, image.shape[1] // factor
    flat = np.ascontiguousarray(image, dtype=np.float32).reshape(image.shape[:2] + (-1,))
    out = np.empty((h, w, flat.shape[2]), np.float32)
    _box_mean_into(flat, factor, out)
    return out.reshape((h, w) + image.shape[2:])


def background_image(background, height: int, width: int) -> np.ndarray:
    """A float32 (H, W, 3) background from an RGB colour (floats in [0, 1]) or an image
    (uint8 or float, resized to the output size)."""
    arr = np.asarray(background)
    if arr.ndim == 1:
        if arr.shape != (3,):
            raise ValueError(f"a background colour needs 3 values, got {arr.shape[0]}")
        return np.broadcast_to(arr.astype(np.float32), (height, width, 3))
    if arr.dtype == np.uint8:
        arr = arr.astype(np.float32) / 255.0
    arr = arr.astype(np.float32)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    if arr.shape[:2] != (height, width):
        arr = cv2.resize(arr, (width, height), interpolation=cv2.INTER_AREA)
    return arr[:, :, :3]


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _over_into(foreground, alpha, background, out):
    for row in range(out.shape[0]):
        for col in range(out.shape[1]):
            rest = 1.0 - alpha[row, col]
            for k in range(3):
                value = foreground[row, col, k] + rest * background[row, col, k]
                out[row, col, k] = min(max(value, 0.0), 1.0)


def over(foreground: np.ndarray, alpha: np.ndarray, background) -> np.ndarray:
    """Porter-Duff "over" with a premultiplied foreground, out = fg + (1 - alpha) bg, clipped
    to [0, 1] (float32; one pass, since the dataset composites every image)."""
    h, w = alpha.shape
    bg = background_image(background, h, w)
    out = np.empty((h, w, 3), np.float32)
    _over_into(np.asarray(foreground, np.float32), np.asarray(alpha, np.float32), bg, out)
    return out


OPACITY_FLOOR = 1.0 / 255.0  # the least opacity a texture carries (floored_opacity)


def floored_opacity(texture: np.ndarray) -> np.ndarray:
    """A four-channel texture (RGB albedo, opacity o; float, or uint8 read as i / 255) with its
    opacity carried as o' = F + (1 - F) o, F = ``OPACITY_FLOOR``: rendered with it, every
    covered pixel keeps its shaded colour (:func:`drawn_over_room`), also where o = 0. o' is
    affine in o, so the bilinear lookup of o' is the affine map of o's. A uint8 texture stays
    uint8 (a quarter of a float one's memory, which every pixel's lookup goes through): its
    opacity i becomes rint(1 + 254 i / 255), o' exactly where o is 0 or 1 and within half a
    step (1 / 510) elsewhere."""
    if texture.dtype == np.uint8:
        out = texture.copy()
        out[..., 3] = np.rint(1.0 + texture[..., 3] * np.float32(254.0 / 255.0))
        return out
    out = np.array(texture, np.float32)
    out[..., 3] = OPACITY_FLOOR + (1.0 - OPACITY_FLOOR) * out[..., 3]
    return out


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _over_room_into(colour, coverage, room, floor, out_colour, out_coverage):
    """Per pixel: s = c / o', o = (o' - F) / (1 - F), A = o + q (1 - o), out = (s A, A)."""
    for row in range(coverage.shape[0]):
        for col in range(coverage.shape[1]):
            carried = coverage[row, col]
            if carried <= 0.0:
                out_coverage[row, col] = 0.0
                for k in range(3):
                    out_colour[row, col, k] = 0.0
                continue
            opacity = min(max((carried - floor) / (1.0 - floor), 0.0), 1.0)
            q = min(max(room[row, col], 0.0), 1.0)
            drawn = opacity + q * (1.0 - opacity)
            out_coverage[row, col] = drawn
            for k in range(3):
                out_colour[row, col, k] = colour[row, col, k] / carried * drawn


def drawn_over_room(
    colour: np.ndarray, coverage: np.ndarray, room: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Premultiplied colour (H, W, 3) and coverage (H, W) of a head whose texture's opacity
    lets the frame behind show, drawn whole where that frame is the room: from one render
    with a :func:`floored_opacity` texture (``colour``, ``coverage``) and ``room`` (H, W), each
    pixel's share q of the frame behind that is the room rather than the person (None: 0).

    Each covered pixel of the render holds c = o' s and o' (render/renderer.py: the shaded
    colour s premultiplied by the texture's opacity), o' >= F, 0 elsewhere; so s = c / o'
    and o = (o' - F) / (1 - F), the opacity the texture's own would give. The render with
    that opacity is lit = (o s, o), the head drawn opaque (the albedo alone) whole = (s, 1),
    and out = (1 - q) lit + q whole = (s A, A), A = o + q (1 - o): one render for the two. A
    texel the model leaves to the frame (the photo's hair over the unseen scalp) shows the
    frame only where the frame holds the person there; where the turned frame uncovers the
    room the model is drawn."""
    colour = np.ascontiguousarray(colour, np.float32)
    coverage = np.ascontiguousarray(coverage, np.float32)
    room = np.zeros_like(coverage) if room is None else np.asarray(room, np.float32)
    out_colour, out_coverage = np.empty_like(colour), np.empty_like(coverage)
    _over_room_into(colour, coverage, room, np.float32(OPACITY_FLOOR), out_colour, out_coverage)
    return out_colour, out_coverage
