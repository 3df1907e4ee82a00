"""Cast shadows of directional lights by shadow mapping (Williams 1978), numba.

Phong's eq 3.7 lights every surface point that faces a light, so the nose never shadows the
cheek and the brows never darken the eye sockets: under a light from the side (Extended
Yale B reaches 130 degrees of azimuth) a face looks flat. With shadows on, each directional
light gets a depth map of the posed mesh seen from the light (a parallel projection along
-L into a square grid covering the mesh), and a pixel's diffuse and specular terms of that
light are scaled by how much of that light reaches the point (:func:`lit_fraction`).

That share is not a hard 0 or 1. Skin is not a hard surface: light entering it scatters a
few millimetres before it leaves (the diffuse mean free path of skin, Jensen et al. 2001,
"A practical model for subsurface light transport"), so a shadow's edge on a face fades over
a few millimetres, and the lit skin around a cast shadow (the cheek beside the nose's shadow)
bounces part of the light into it. A hard, ambient-only shadow map drew the nose's shadow
as a black, stair-stepped wedge across the cheek under a lamp 20-35 degrees to the side,
where photographs (Extended Yale B) show a soft grey one. So the share f is
the percentage-closer filtering (Reeves et al. 1987) of the map over a 3 x 3 grid of taps
spanning the penumbra P (:data:`SHADOW_PENUMBRA`, in model units: cm), each tap the bilinear
share of its 2 x 2 texels holding nothing nearer to the light; the diffuse term is lit by
f + b (1 - f), b the share of the direct light bounced into the shadow
(:data:`SHADOW_BOUNCE`), the specular one by f alone (shading.shading_terms_into). A
slope-scaled depth bias, grown with each tap's offset, keeps lit surfaces from shadowing
themselves.

Light space: L the unit direction toward the light, U and V with U x V = L, so that (U, V, L)
is oriented like the camera's (x, y, z) and the rasteriser's back-face culling applies as is;
map x = (p . U - u0) / texel, map y = (v0 - p . V) / texel (y down), depth = -p . L.
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS
from .raster import rasterize_into

SHADOW_BIAS_TEXELS = 1.5  # constant depth bias, in texels
SHADOW_MAX_SLOPE = 4.0  # the slope-scaled bias saturates at this tan(angle to the light)
SHADOW_PENUMBRA = 0.4  # cm (model units) over which a shadow's edge fades
SHADOW_BOUNCE = 0.15  # share of a light's diffuse term that still reaches its cast shadow


@numba.njit(cache=True, **KERNEL_OPTIONS)
def light_axes(lx, ly, lz):
    """(U, V) orthonormal with U x V = L for a unit L."""
    # a helper axis not parallel to L
    if abs(ly) < 0.9:
        hx, hy, hz = 0.0, 1.0, 0.0
    else:
        hx, hy, hz = 1.0, 0.0, 0.0
    # U = normalize(H x L), V = L x U
    ux = hy * lz - hz * ly
    uy = hz * lx - hx * lz
    uz = hx * ly - hy * lx
    length = np.sqrt(ux * ux + uy * uy + uz * uz)
    ux /= length
    uy /= length
    uz /= length
    vx = ly * uz - lz * uy
    vy = lz * ux - lx * uz
    vz = lx * uy - ly * ux
    return ux, uy, uz, vx, vy, vz


@numba.njit(cache=True, **KERNEL_OPTIONS)
def shadow_map_into(
    world, triangles, occluders, lx, ly, lz, light_xy, light_depth, depth_buf, tri_buf, bary_buf
):
    """Project ``world`` (N, 3) into the light's grid (``light_xy``, ``light_depth``) and
    rasterize its depth map into ``depth_buf`` (S, S). Returns the texel size."""
    ux, uy, uz, vx, vy, vz = light_axes(lx, ly, lz)
    size = depth_buf.shape[0]
    u_lo = np.inf
    u_hi = -np.inf
    v_lo = np.inf
    v_hi = -np.inf
    for i in range(world.shape[0]):
        u = world[i, 0] * ux + world[i, 1] * uy + world[i, 2] * uz
        v = world[i, 0] * vx + world[i, 1] * vy + world[i, 2] * vz
        light_xy[i, 0] = u
        light_xy[i, 1] = v
        light_depth[i] = -(world[i, 0] * lx + world[i, 1] * ly + world[i, 2] * lz)
        u_lo = min(u_lo, u)
        u_hi = max(u_hi, u)
        v_lo = min(v_lo, v)
        v_hi = max(v_hi, v)
    texel = max(max(u_hi - u_lo, v_hi - v_lo) / (size - 3), 1e-9)  # a texel of margin
    for i in range(world.shape[0]):
        light_xy[i, 0] = (light_xy[i, 0] - u_lo) / texel + 1.0
        light_xy[i, 1] = (v_hi - light_xy[i, 1]) / texel + 1.0
    depth_buf[:] = np.inf
    tri_buf[:] = -1
    rasterize_into(
        light_xy, light_depth, triangles, occluders, False, True, depth_buf, tri_buf, bary_buf
    )
    return texel


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _closer_fraction(x, y, threshold, depth_map):
    """Percentage-closer filtering: the bilinear share of the 2 x 2 map texels around (x, y)
    that hold nothing nearer to the light than ``threshold``."""
    size = depth_map.shape[0]
    c0 = min(max(int(np.floor(x)), 0), size - 2)
    r0 = min(max(int(np.floor(y)), 0), size - 2)
    fx = min(max(x - c0, 0.0), 1.0)
    fy = min(max(y - r0, 0.0), 1.0)
    lit = 0.0
    for dr in range(2):
        for dc in range(2):
            w = (fx if dc else 1.0 - fx) * (fy if dr else 1.0 - fy)
            if threshold <= depth_map[r0 + dr, c0 + dc]:
                lit += w
    return lit


@numba.njit(cache=True, **KERNEL_OPTIONS)
def lit_fraction(x, y, depth, cos_to_light, depth_map, texel):
    """How much of a light reaches the surface point at map position (x, y) and ``depth``
    directly: the percentage-closer share f over a 3 x 3 grid of taps spanning the penumbra
    P (:data:`SHADOW_PENUMBRA`, each tap's bias grown by its offset times the surface's
    slope to the light, so that the wider footprint does not shadow a lit slope)."""
    slope = min(
        np.sqrt(max(1.0 - cos_to_light * cos_to_light, 0.0)) / max(cos_to_light, 1e-3),
        SHADOW_MAX_SLOPE,
    )
    bias = texel * (SHADOW_BIAS_TEXELS + slope)
    step = 0.5 * SHADOW_PENUMBRA / texel  # map texels between taps
    lit = 0.0
    for i in range(-1, 2):
        for j in range(-1, 2):
            offset = step * np.sqrt(float(i * i + j * j))
            lit += _closer_fraction(
                x + i * step, y + j * step, depth - bias - offset * texel * slope, depth_map
            )
    return lit / 9.0
