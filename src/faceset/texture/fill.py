"""Completing a texture: the mirrored side first (faces are nearly symmetric), then a smooth
push-pull fill for what neither side saw.

Mirroring: each texel's surface point on the mean face, reflected in the face's plane of
symmetry (x -> -x in model space), has a nearest texel: its mirror. Computed once per model.
A texel keeps its own sample where the photo saw it well and takes its mirror's where the
direct view was grazing or absent: weights w_d^2 and (w_m (1 - w_d))^2, so a frontal direct
view is never averaged with the other cheek (faces are not exactly symmetric).

Push-pull (Gortler et al. 1996): average the known texels down a pyramid (weights included),
then fill every unknown texel from the coarsest level that knows its neighbourhood, blending
levels upward so no seam shows.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .atlas import TexelMap

MIRROR_DISTANCE = 0.5  # cm: farther than this from any texel, a point has no mirror


def mirror_texels(texels: TexelMap, points: np.ndarray) -> np.ndarray:
    """(H, W) flat index of each texel's mirror texel, -1 where there is none, from the texels'
    surface ``points`` (H, W, 3) on a symmetric (mean) head."""
    covered = np.flatnonzero(texels.covered.ravel())
    p = points.reshape(-1, 3)[covered]
    mirrored = p * np.array([-1.0, 1.0, 1.0])
    distance, nearest = cKDTree(p).query(mirrored)
    out = np.full(texels.covered.size, -1, dtype=np.int64)
    ok = distance < MIRROR_DISTANCE
    out[covered[ok]] = covered[nearest[ok]]
    return out.reshape(texels.shape)


def at_mirror(values: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """Each texel's mirror texel's value, of ``values`` (H, W) or (H, W, C); 0 where a texel
    has no mirror (``mirror_texels``)."""
    flat = values.reshape(mirror.size, -1)
    m = mirror.ravel()
    has = m >= 0
    out = np.zeros_like(flat)
    out[has] = flat[m[has]]
    return out.reshape(values.shape)


def symmetric_merge(colour: np.ndarray, weight: np.ndarray, mirror: np.ndarray):
    """Each texel's own and mirrored samples, weighted w_d^2 and (w_m (1 - w_d))^2.
    Returns (colour, weight): the weight is the better of the two."""
    flat_c = colour.reshape(-1, colour.shape[-1])
    flat_w = weight.ravel()
    mw = at_mirror(weight, mirror).ravel()
    mc = at_mirror(colour, mirror).reshape(flat_c.shape)
    a, b = flat_w**2, (mw * (1.0 - flat_w)) ** 2
    total = a + b
    merged = np.where(
        total[:, None] > 0,
        (a[:, None] * flat_c + b[:, None] * mc) / np.maximum(total, 1e-12)[:, None],
        0.0,
    )
    return merged.reshape(colour.shape).astype(np.float32), np.maximum(flat_w, mw).reshape(
        weight.shape
    )


def push_pull(colour: np.ndarray, known: np.ndarray, levels: int = 10) -> np.ndarray:
    """Fill the texels where ``known`` (H, W) is 0 (weights in [0, 1]) from a weighted pyramid."""
    w = known.astype(np.float32)
    c = colour.astype(np.float32) * w[..., None]
    pyramid = [(c, w)]
    for _ in range(levels):
        c, w = pyramid[-1]
        if min(w.shape) < 2:
            break
        c = cv2.resize(c, (w.shape[1] // 2, w.shape[0] // 2), interpolation=cv2.INTER_AREA)
        w = cv2.resize(w, (w.shape[1] // 2, w.shape[0] // 2), interpolation=cv2.INTER_AREA)
        pyramid.append((c, w))
    c, w = pyramid[-1]
    filled = c / np.maximum(w, 1e-6)[..., None]
    for c, w in reversed(pyramid[:-1]):
        up = cv2.resize(filled, (w.shape[1], w.shape[0]), interpolation=cv2.INTER_LINEAR)
        alpha = np.clip(w, 0, 1)[..., None]
        own = c / np.maximum(w, 1e-6)[..., None]
        filled = alpha * own + (1 - alpha) * up
    return filled.astype(np.float32)


def inpaint(maps: np.ndarray, mask: np.ndarray, radius: float) -> np.ndarray:
    """``maps`` (H, W, C) float with the texels of ``mask`` (H, W bool) painted in from the
    texels around them by Telea's fast marching method (Telea 2004, "An image inpainting
    technique based on the fast marching method"): each masked texel, taken from the edge
    inward, is the weighted mean of the known texels within ``radius`` extrapolated along
    their gradients, so that an edge crossing the mask (a brow under a frame's bar) carries
    on across it where a smooth fill would blur it away. Works on the bounding box of the
    mask only, on each channel quantised to 16 bits (OpenCV's float variant extrapolates the
    gradients far beyond the known range); ``maps`` must lie in [0, 1]."""
    if not mask.any():
        return maps
    rows, cols = np.nonzero(mask)
    pad = int(np.ceil(2 * radius)) + 2
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, mask.shape[0])
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, mask.shape[1])
    hole = mask[r0:r1, c0:c1].astype(np.uint8)
    out = maps.copy()
    top = np.float32(np.iinfo(np.uint16).max)
    for c in range(maps.shape[2]):
        window = np.rint(np.clip(maps[r0:r1, c0:c1, c], 0.0, 1.0) * top).astype(np.uint16)
        painted = cv2.inpaint(window, hole, radius, cv2.INPAINT_TELEA).astype(np.float32) / top
        out[r0:r1, c0:c1, c] = np.where(hole > 0, painted, maps[r0:r1, c0:c1, c])
    return out
