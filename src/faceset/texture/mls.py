"""Moving Least Squares image deformation (Schaefer, McPhail & Warren 2006; sec 6.3.3).

Handles p_i move to q_i. At each point v the best transformation l_v minimises

    E_c = sum_i w_i |l_v(p_i) - q_i|^2,   w_i = 1 / |p_i - v|^(2 alpha)          (6.1, 6.2)

With the weighted centroids p*, q* (6.4) and p^_i = p_i - p*, q^_i = q_i - q*, l_v(x) =
(x - p*) M + q* (6.6), and M is

- affine (6.8, 6.9): M = (sum_i w_i p^_i^T p^_i)^-1 sum_j w_j p^_j^T q^_j;
- similarity: with points as complex numbers, M is the multiplier
  z = sum_i w_i conj(p^_i) q^_i / sum_i w_i |p^_i|^2 (a rotation and a uniform scale);
- rigid (6.10, 6.11): the rotation of the SVD of sum_i w_i p^_i^T q^_i, which in 2D is the
  unit complex number z / |z| of the similarity case.

f(p_i) = q_i (interpolation), p = q gives the identity, and f is smooth where v is away from
the handles. A numba kernel, parallel over the points.
"""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS

KINDS = ("affine", "similarity", "rigid")
EPS = 1e-8


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _weight(p, j, vx, vy, alpha):
    """w_j = 1 / |p_j - v|^(2 alpha) (eq 6.2)."""
    d2 = max((p[j, 0] - vx) ** 2 + (p[j, 1] - vy) ** 2, EPS)
    return 1.0 / d2 if alpha == 1.0 else 1.0 / d2**alpha


@numba.njit(cache=True, parallel=True, **KERNEL_OPTIONS)
def _deform(points, p, q, kind, alpha, out):
    """kind: 0 affine, 1 similarity, 2 rigid."""
    n, k = points.shape[0], p.shape[0]
    for i in numba.prange(n):
        vx, vy = points[i, 0], points[i, 1]
        wsum = 0.0
        px = py = qx = qy = 0.0
        for j in range(k):
            wj = _weight(p, j, vx, vy, alpha)
            wsum += wj
            px += wj * p[j, 0]
            py += wj * p[j, 1]
            qx += wj * q[j, 0]
            qy += wj * q[j, 1]
        px /= wsum
        py /= wsum
        qx /= wsum
        qy /= wsum
        xx, xy = vx - px, vy - py
        if kind == 0:
            a00 = a01 = a11 = 0.0
            b00 = b01 = b10 = b11 = 0.0
            for j in range(k):
                wj = _weight(p, j, vx, vy, alpha)
                hx, hy = p[j, 0] - px, p[j, 1] - py
                gx, gy = q[j, 0] - qx, q[j, 1] - qy
                a00 += wj * hx * hx
                a01 += wj * hx * hy
                a11 += wj * hy * hy
                b00 += wj * hx * gx
                b01 += wj * hx * gy
                b10 += wj * hy * gx
                b11 += wj * hy * gy
            det = a00 * a11 - a01 * a01
            # (x A^-1) B with A symmetric 2x2
            ux = (xx * a11 - xy * a01) / det
            uy = (-xx * a01 + xy * a00) / det
            out[i, 0] = ux * b00 + uy * b10 + qx
            out[i, 1] = ux * b01 + uy * b11 + qy
        else:
            # complex arithmetic: z = sum w conj(p^) q^
            zr = zi = mu = 0.0
            for j in range(k):
                wj = _weight(p, j, vx, vy, alpha)
                hx, hy = p[j, 0] - px, p[j, 1] - py
                gx, gy = q[j, 0] - qx, q[j, 1] - qy
                zr += wj * (hx * gx + hy * gy)
                zi += wj * (hx * gy - hy * gx)
                mu += wj * (hx * hx + hy * hy)
            if kind == 1:
                zr /= mu
                zi /= mu
            else:
                norm = max(np.sqrt(zr * zr + zi * zi), EPS)
                zr /= norm
                zi /= norm
            out[i, 0] = xx * zr - xy * zi + qx
            out[i, 1] = xx * zi + xy * zr + qy


def mls_deform(
    points: np.ndarray, p: np.ndarray, q: np.ndarray, kind: str = "rigid", alpha: float = 1.0
) -> np.ndarray:
    """f(v) for points (N, 2) given handles p -> q (K, 2) (see the module docstring)."""
    if kind not in KINDS:
        raise ValueError(f"MLS kind must be one of {', '.join(KINDS)}")
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    out = np.empty_like(points)
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    _deform(points, p, q, KINDS.index(kind), float(alpha), out)
    return out


def mls_warp(
    image: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    size: tuple[int, int],
    kind: str = "rigid",
    alpha: float = 1.0,
) -> np.ndarray:
    """Backward mapping: an image of ``size`` (height, width) whose pixel v shows ``image`` at
    f(v), with f the MLS deformation taking the output's handles p to the input's q."""
    import cv2

    h, w = size
    rows, cols = np.mgrid[0:h, 0:w]
    grid = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(np.float64)
    src = mls_deform(grid, p, q, kind, alpha).reshape(h, w, 2).astype(np.float32)
    return cv2.remap(
        image, src[..., 0], src[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
