"""Bilinear texture lookup with the OBJ convention: u to the right, v upward, both in [0, 1].

Texel (row, col) of an (H, W) texture sits at u = col / (W - 1), v = 1 - row / (H - 1).
Coordinates outside [0, 1] are clamped to the border (edge texels repeat).

A texture is float (values as they are) or uint8 (value i read as i / 255 through
:data:`UINT8_VALUES`, the float32 numbers ``astype(np.float32) / 255`` gives, so a uint8
texture renders exactly as its float conversion does, from a quarter of the memory).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import overload

from ..kernels import KERNEL_OPTIONS

UINT8_VALUES = np.arange(256, dtype=np.uint8).astype(np.float32) / 255.0


def texel(texture, row, col, channel):
    """texture[row, col, channel] as a float in [0, 1] for uint8 textures (the kernels' one
    texel read; compiled by the overload below)."""
    value = texture[row, col, channel]
    return UINT8_VALUES[value] if texture.dtype == np.uint8 else value


@overload(texel, jit_options=KERNEL_OPTIONS)
def _texel(texture, row, col, channel):
    if texture.dtype == types.uint8:
        return lambda texture, row, col, channel: UINT8_VALUES[texture[row, col, channel]]
    return lambda texture, row, col, channel: texture[row, col, channel]


@numba.njit(cache=True, **KERNEL_OPTIONS)
def bilinear_into(texture, u, v, out):
    """Write the bilinear sample of ``texture`` (H, W, C; float, or uint8 read as i / 255)
    at (u, v) into ``out`` (C,)."""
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
        top = texel(texture, r0, c0, k) * (1.0 - fx) + texel(texture, r0, c1, k) * fx
        bottom = texel(texture, r1, c0, k) * (1.0 - fx) + texel(texture, r1, c1, k) * fx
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
