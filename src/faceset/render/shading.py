"""Illumination: Phong (eq 3.7) with directional lights, and 9-coefficient spherical harmonics.

Phong, per colour channel c, at a surface point with albedo R, unit normal N, unit direction
to the light L, reflected direction F = 2 (N . L) N - L and unit direction to the viewer V:

    I_c = R_c (I_a,c + sum_lights I_dir,c max(L . N, 0)) + sum_lights K_s I_dir,c max(F . V, 0)^n

(eq 3.7; the specular term only where L . N > 0). Light directions live in camera space:
azimuth a > 0 puts the light on the subject's right (image left, -x), elevation e > 0 above:

    L(a, e) = (-sin a cos e, sin e, cos a cos e)

With spherical harmonics (Ramamoorthi & Hanrahan 2001) the ambient + diffuse factor is the
irradiance E_c(N) = sum_k s_k,c Y_k(N) over the 9 real SH basis functions of bands 0-2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS
from ..scene import Lighting
from .shadow import SHADOW_BOUNCE


def light_vector(azimuth: float, elevation: float) -> np.ndarray:
    """Unit direction toward a light at (azimuth, elevation) degrees, camera space."""
    a, e = np.radians([azimuth, elevation])
    return np.array([-np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])


def sh_basis(normals: np.ndarray) -> np.ndarray:
    """The 9 real spherical-harmonic basis functions at unit normals (N, 3) -> (N, 9)."""
    n = np.atleast_2d(normals)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    return np.stack(
        [
            np.full_like(x, 0.282095),
            0.488603 * y,
            0.488603 * z,
            0.488603 * x,
            1.092548 * x * y,
            1.092548 * y * z,
            0.315392 * (3.0 * z * z - 1.0),
            1.092548 * x * z,
            0.546274 * (x * x - y * y),
        ],
        axis=1,
    )


@dataclass(frozen=True)
class LightingArrays:
    """A :class:`Lighting` packed as arrays for the numba kernels."""

    ambient: np.ndarray  # (3,)
    directions: np.ndarray  # (L, 3) unit vectors toward the lights
    intensities: np.ndarray  # (L, 3)
    specular: float
    shininess: float
    sh: np.ndarray  # (9, 3)
    use_sh: bool
    shadows: bool

    @classmethod
    def of(cls, lighting: Lighting) -> LightingArrays:
        n = len(lighting.lights)
        directions = np.zeros((n, 3), dtype=np.float32)
        intensities = np.zeros((n, 3), dtype=np.float32)
        for i, light in enumerate(lighting.lights):
            directions[i] = light_vector(light.azimuth, light.elevation)
            intensities[i] = light.intensity
        use_sh = lighting.spherical_harmonics is not None
        sh = np.asarray(lighting.spherical_harmonics if use_sh else np.zeros((9, 3)), np.float32)
        return cls(
            ambient=np.asarray(lighting.ambient, dtype=np.float32),
            directions=directions,
            intensities=intensities,
            specular=float(lighting.specular),
            shininess=float(lighting.shininess),
            sh=sh,
            use_sh=use_sh,
            shadows=bool(lighting.shadows),
        )


@numba.njit(cache=True, **KERNEL_OPTIONS)
def sh_irradiance(nx, ny, nz, sh, c):
    """E_c(N) = sum_k s_k,c Y_k(N) over the 9 real SH basis functions (bands 0-2)."""
    return (
        0.282095 * sh[0, c]
        + 0.488603 * (ny * sh[1, c] + nz * sh[2, c] + nx * sh[3, c])
        + 1.092548 * (nx * ny * sh[4, c] + ny * nz * sh[5, c] + nx * nz * sh[7, c])
        + 0.315392 * (3.0 * nz * nz - 1.0) * sh[6, c]
        + 0.546274 * (nx * nx - ny * ny) * sh[8, c]
    )


@numba.njit(cache=True, **KERNEL_OPTIONS)
def shading_terms_into(
    nx,
    ny,
    nz,
    vx,
    vy,
    vz,
    ambient,
    directions,
    intensities,
    ks,
    shininess,
    sh,
    use_sh,
    lit,
    diffuse,
    specular,
):
    """Diffuse factor and specular term (3,) of eq 3.7 at unit normal N and view V. ``lit[j]``
    is how much of light j reaches the point (1 unshadowed, 0 in its cast shadow:
    render/shadow.py): its specular term is scaled by it, its diffuse one by
    lit + b (1 - lit), b = ``SHADOW_BOUNCE`` the share the lit skin around bounces into a
    shadow (bounced light is diffuse: it draws no highlight)."""
    for c in range(3):
        diffuse[c] = max(sh_irradiance(nx, ny, nz, sh, c), 0.0) if use_sh else ambient[c]
        specular[c] = 0.0
    for j in range(directions.shape[0]):
        lx = directions[j, 0]
        ly = directions[j, 1]
        lz = directions[j, 2]
        ndl = nx * lx + ny * ly + nz * lz
        if ndl <= 0.0:
            continue
        if not use_sh:
            reached = lit[j] + SHADOW_BOUNCE * (1.0 - lit[j])
            for c in range(3):
                diffuse[c] += intensities[j, c] * ndl * reached
        if ks > 0.0 and lit[j] > 0.0:
            # F . V with the reflected direction F = 2 (N . L) N - L
            fv = (2.0 * ndl * nx - lx) * vx + (2.0 * ndl * ny - ly) * vy
            fv += (2.0 * ndl * nz - lz) * vz
            if fv > 0.0:
                highlight = ks * fv**shininess * lit[j]
                for c in range(3):
                    specular[c] += intensities[j, c] * highlight


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _shade_normals_into(normals, views, ambient, directions, intensities, ks, n, sh, use_sh, d, s):
    lit = np.ones(directions.shape[0], dtype=np.float32)  # no shadows for loose normals
    for i in range(normals.shape[0]):
        shading_terms_into(
            normals[i, 0],
            normals[i, 1],
            normals[i, 2],
            views[i, 0],
            views[i, 1],
            views[i, 2],
            ambient,
            directions,
            intensities,
            ks,
            n,
            sh,
            use_sh,
            lit,
            d[i],
            s[i],
        )


def shading_terms(
    normals: np.ndarray, lighting: Lighting, views: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Diffuse factors and specular terms (N, 3) at unit normals, so that the shaded colour
    is ``albedo * diffuse + specular``; ``views`` defaults to +z (parallel projection)."""
    normals = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
    if views is None:
        views = np.broadcast_to(np.float32([0, 0, 1]), normals.shape)
    views = np.ascontiguousarray(views, dtype=np.float32).reshape(-1, 3)
    arrays = LightingArrays.of(lighting)
    diffuse = np.empty_like(normals)
    specular = np.empty_like(normals)
    _shade_normals_into(
        normals,
        views,
        arrays.ambient,
        arrays.directions,
        arrays.intensities,
        arrays.specular,
        arrays.shininess,
        arrays.sh,
        arrays.use_sh,
        diffuse,
        specular,
    )
    return diffuse, specular
