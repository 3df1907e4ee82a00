"""Preprocessing of the input photo: anisotropic (Perona-Malik) diffusion (sec 5.1.4).

Diffusion smooths noise inside regions while keeping the edges of eyes and mouth, which a
Gaussian blur would wash out (Fig 5.6). Perona & Malik (1990), explicit scheme on the
4-neighbourhood:

    I <- I + lambda sum_{d in N, S, E, W} g(|grad_d I|) grad_d I,   g(s) = exp(-(s / K)^2)

with grad_d I the difference to the neighbour in direction d (zero flux at the border) and,
for colour, |grad_d I| the Euclidean norm over the three channels, so all channels stop at the
same edges. Stable for lambda <= 0.25. (OpenCV's ``ximgproc.anisotropicDiffusion`` is
another filter, unstable at faceset's step: docs/design.md, bench/diffusion.py.)
"""

from __future__ import annotations

import numba
import numpy as np

from ..errors import ParameterError
from ..kernels import KERNEL_OPTIONS

DEFAULT_ITERATIONS = 20  # sec 5.1.4, Fig 5.6b


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _conductance(image, r0, c0, r1, c1, inv_k2):
    """g(|I(r0, c0) - I(r1, c1)|) over the channels."""
    m = 0.0
    for ch in range(image.shape[2]):
        d = image[r0, c0, ch] - image[r1, c1, ch]
        m += d * d
    return np.exp(-m / image.shape[2] * inv_k2)


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _diffuse(image, iterations, step, k):
    h, w, c = image.shape
    inv_k2 = 1.0 / (k * k)
    out = image.copy()
    gx = np.zeros((h, w), dtype=np.float32)  # conductance to the right neighbour
    gy = np.zeros((h, w), dtype=np.float32)  # ... and to the one below
    for _ in range(iterations):
        src = out.copy()
        for r in range(h):
            for col in range(w):
                gx[r, col] = _conductance(src, r, col, r, col + 1, inv_k2) if col + 1 < w else 0.0
                gy[r, col] = _conductance(src, r, col, r + 1, col, inv_k2) if r + 1 < h else 0.0
        for r in range(h):
            for col in range(w):
                for ch in range(c):
                    v = src[r, col, ch]
                    f = 0.0
                    if col + 1 < w:
                        f += gx[r, col] * (src[r, col + 1, ch] - v)
                    if col > 0:
                        f += gx[r, col - 1] * (src[r, col - 1, ch] - v)
                    if r + 1 < h:
                        f += gy[r, col] * (src[r + 1, col, ch] - v)
                    if r > 0:
                        f += gy[r - 1, col] * (src[r - 1, col, ch] - v)
                    out[r, col, ch] = v + step * f
    return out


def anisotropic_diffusion(
    rgb: np.ndarray, iterations: int = DEFAULT_ITERATIONS, step: float = 0.2, k: float = 15.0
) -> np.ndarray:
    """Perona-Malik diffusion of an RGB (or grey) uint8 image; ``iterations=0`` returns it
    unchanged. ``k`` is the edge threshold in grey levels (differences well above it are
    kept), ``step`` the time step lambda.
    """
    if iterations < 0:
        raise ParameterError(f"diffusion iterations must be >= 0, got {iterations}")
    if not 0 < step <= 0.25:
        raise ParameterError(f"the diffusion step must be in (0, 0.25], got {step}")
    if iterations == 0:
        return rgb
    image = np.asarray(rgb, dtype=np.float32)
    grey = image.ndim == 2
    image = np.ascontiguousarray(image[:, :, None] if grey else image)
    out = np.clip(np.rint(_diffuse(image, int(iterations), float(step), float(k))), 0, 255)
    out = out.astype(np.uint8)
    return out[:, :, 0] if grey else out
