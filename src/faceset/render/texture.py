"""Bilinear texture lookup with the OBJ convention: u to the right, v upward, both in [0, 1].

Texel (row, col) of an (H, W) texture sits at u = col / (W - 1), v = 1 - row / (H - 1).
Coordinates outside [0, 1] are clamped to the border (edge texels repeat).
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS


@numba.njit(cache=True, **KERNEL_OPTIONS)
def bilinear_into(texture, u, v, out):
    """Write the bilinear sample of ``texture`` (H, W, C) at (u, v) into ``out`` (C,)."""
    height = texture.shape[0]
    width = texture.shape[1]
    x = min(max(u, 0.0), 1.0) * (width - 1)
    y = (1.0 - min(max(v, 0.0), 1.0)) * (height - 1)
    c0 = min(int(x), width - 2) if width > 1 else 0
    r0 = min(int(y), height - 2) if height > 1 else 0
    c1 = min(c0 + 1, width - 1)
    r1 = min(r0 + 1, height - 1)
    fx = x - c0
    fy = y - r0
    for k in range(texture.shape[2]):
        top = texture[r0, c0, k] * (1.0 - fx) + texture[r0, c1, k] * fx
        bottom = texture[r1, c0, k] * (1.0 - fx) + texture[r1, c1, k] * fx
        out[k] = top * (1.0 - fy) + bottom * fy


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _sample_into(texture, uv, out):
    for i in range(uv.shape[0]):
        bilinear_into(texture, uv[i, 0], uv[i, 1], out[i])


def sample_texture(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (..., C) of a float texture at texture coordinates uv (..., 2)."""
    texture = np.ascontiguousarray(texture, dtype=np.float32)
    flat = np.ascontiguousarray(np.reshape(uv, (-1, 2)), dtype=np.float32)
    out = np.empty((len(flat), texture.shape[2]), dtype=np.float32)
    _sample_into(texture, flat, out)
    return out.reshape(np.shape(uv)[:-1] + (texture.shape[2],))
