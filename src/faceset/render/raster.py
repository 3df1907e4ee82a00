"""Z-buffer triangle rasterizer (numba): per-pixel depth, triangle id and barycentrics.

Pixel centres are at integer coordinates (pixel (row, col) covers x in [col - 0.5, col + 0.5]).
A pixel belongs to a triangle when its centre lies inside it (edge functions, Pineda 1988);
the nearest triangle wins. Barycentrics are perspective-correct for the perspective camera:
screen-space weights b_i become (b_i / d_i) / sum_j (b_j / d_j), and the depth test uses the
interpolated 1/d; for the parallel projections both are plain linear interpolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS

# Pixel centres this close (in barycentric units) outside a triangle still count as inside,
# so that centres lying exactly on a mesh border are not lost to float rounding.
EDGE_TOLERANCE = 1e-6
OCCLUSION_RUN = 32  # triangles per occlusion test
OCCLUSION_MARGIN = 1e-3  # depth units: a run counts as hidden only behind nearer surfaces


@dataclass(frozen=True)
class Raster:
    """Rasterizer buffers of one image."""

    depth: np.ndarray  # (H, W) float32, +inf where empty
    triangle: np.ndarray  # (H, W) int32, -1 where empty
    barycentric: np.ndarray  # (H, W, 3) float32

    @property
    def mask(self) -> np.ndarray:
        return self.triangle >= 0


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _draw_triangles(
    xy, depth, triangles, first, last, perspective, cull_back, depth_buf, tri_buf, bary_buf
):
    """Rasterize triangles ``first`` to ``last - 1`` (see :func:`rasterize_into`)."""
    height, width = depth_buf.shape
    for t in range(first, last):
        i0 = triangles[t, 0]
        i1 = triangles[t, 1]
        i2 = triangles[t, 2]
        x0 = np.float64(xy[i0, 0])
        y0 = np.float64(xy[i0, 1])
        x1 = np.float64(xy[i1, 0])
        y1 = np.float64(xy[i1, 1])
        x2 = np.float64(xy[i2, 0])
        y2 = np.float64(xy[i2, 1])
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0.0 or (cull_back and area > 0.0):
            continue
        xmin = max(int(np.ceil(min(x0, x1, x2))), 0)
        xmax = min(int(np.floor(max(x0, x1, x2))), width - 1)
        ymin = max(int(np.ceil(min(y0, y1, y2))), 0)
        ymax = min(int(np.floor(max(y0, y1, y2))), height - 1)
        if xmin > xmax or ymin > ymax:
            continue
        d0 = np.float64(depth[i0])
        d1 = np.float64(depth[i1])
        d2 = np.float64(depth[i2])
        inv_area = 1.0 / area
        for row in range(ymin, ymax + 1):
            py = np.float64(row)
            for col in range(xmin, xmax + 1):
                px = np.float64(col)
                w0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) * inv_area
                w1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) * inv_area
                w2 = 1.0 - w0 - w1
                if w0 < -EDGE_TOLERANCE or w1 < -EDGE_TOLERANCE or w2 < -EDGE_TOLERANCE:
                    continue
                if perspective:
                    inv_d = w0 / d0 + w1 / d1 + w2 / d2
                    z = 1.0 / inv_d
                    b0 = w0 / d0 * z
                    b1 = w1 / d1 * z
                    b2 = w2 / d2 * z
                else:
                    z = w0 * d0 + w1 * d1 + w2 * d2
                    b0 = w0
                    b1 = w1
                    b2 = w2
                if z < depth_buf[row, col]:
                    depth_buf[row, col] = z
                    tri_buf[row, col] = t
                    bary_buf[row, col, 0] = b0
                    bary_buf[row, col, 1] = b1
                    bary_buf[row, col, 2] = b2


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _run_hidden(xy, depth, triangles, first, last, depth_buf):
    """True when triangles ``first`` to ``last - 1`` cannot win any pixel: at every pixel
    centre of their joint bounding box the z-buffer already holds something nearer than
    their nearest vertex (an interpolated depth is never below the nearest vertex's: a convex
    combination of depths, or of inverse depths for the perspective camera)."""
    height, width = depth_buf.shape
    x_lo = np.inf
    x_hi = -np.inf
    y_lo = np.inf
    y_hi = -np.inf
    nearest = np.inf
    for t in range(first, last):
        for k in range(3):
            i = triangles[t, k]
            x_lo = min(x_lo, xy[i, 0])
            x_hi = max(x_hi, xy[i, 0])
            y_lo = min(y_lo, xy[i, 1])
            y_hi = max(y_hi, xy[i, 1])
            nearest = min(nearest, depth[i])
    limit = nearest - OCCLUSION_MARGIN
    for row in range(max(int(np.ceil(y_lo)), 0), min(int(np.floor(y_hi)), height - 1) + 1):
        for col in range(max(int(np.ceil(x_lo)), 0), min(int(np.floor(x_hi)), width - 1) + 1):
            if depth_buf[row, col] >= limit:
                return False
    return True


@numba.njit(cache=True, **KERNEL_OPTIONS)
def rasterize_into(
    xy, depth, triangles, occluders, perspective, cull_back, depth_buf, tri_buf, bary_buf
):
    """Rasterize into preallocated buffers (depth_buf must hold +inf, tri_buf -1).

    ``cull_back`` skips triangles whose front (counter-clockwise in model space) faces away
    from the camera; in the y-down image such a triangle has a positive signed area.

    Occlusion culling: the first ``occluders`` triangles (the outer surface) are drawn first;
    the rest, in runs of ``OCCLUSION_RUN`` consecutive triangles (which the caller keeps
    spatially compact, see ``render/occlusion.py``), only where :func:`_run_hidden` does not
    prove a run hidden behind what is already drawn. The result is the same as drawing every
    triangle; a closed mouth's teeth and tongue, or the back of an eyeball, cost one bounding
    box test. ``occluders`` equal to the number of triangles draws them all in order.
    """
    n = triangles.shape[0]
    occluders = min(occluders, n)
    _draw_triangles(
        xy, depth, triangles, 0, occluders, perspective, cull_back, depth_buf, tri_buf, bary_buf
    )
    for first in range(occluders, n, OCCLUSION_RUN):
        last = min(first + OCCLUSION_RUN, n)
        if not _run_hidden(xy, depth, triangles, first, last, depth_buf):
            _draw_triangles(
                xy,
                depth,
                triangles,
                first,
                last,
                perspective,
                cull_back,
                depth_buf,
                tri_buf,
                bary_buf,
            )


def empty_buffers(height: int, width: int, batch: int | None = None, clear: bool = False):
    """(depth, triangle, barycentric) buffers, optionally with a batch axis; ``clear`` fills
    them for :func:`rasterize_into` (the renderer's kernels clear their own, in parallel)."""
    lead = () if batch is None else (batch,)
    depth = np.empty(lead + (height, width), dtype=np.float32)
    triangle = np.empty(lead + (height, width), dtype=np.int32)
    bary = np.empty(lead + (height, width, 3), dtype=np.float32)
    if clear:
        depth.fill(np.inf)
        triangle.fill(-1)
        bary.fill(0.0)
    return depth, triangle, bary


def rasterize(
    xy: np.ndarray,
    depth: np.ndarray,
    triangles: np.ndarray,
    height: int,
    width: int,
    perspective: bool = False,
    cull_back: bool = False,
    occluders: int | None = None,
) -> Raster:
    """Rasterize a projected mesh (pixel coordinates and depths, see ``geometry.view``);
    ``occluders`` turns on occlusion culling of the triangles after the first ``occluders``
    (see :func:`rasterize_into`)."""
    depth_buf, tri_buf, bary_buf = empty_buffers(height, width, clear=True)
    rasterize_into(
        np.ascontiguousarray(xy, dtype=np.float32),
        np.ascontiguousarray(depth, dtype=np.float32),
        np.ascontiguousarray(triangles, dtype=np.int32),
        len(triangles) if occluders is None else int(occluders),
        bool(perspective),
        bool(cull_back),
        depth_buf,
        tri_buf,
        bary_buf,
    )
    return Raster(depth=depth_buf, triangle=tri_buf, barycentric=bary_buf)
