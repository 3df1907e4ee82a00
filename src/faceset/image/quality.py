"""Image similarity within a mask: PSNR and SSIM (Wang, Bovik, Sheikh & Simoncelli 2004).

    PSNR = 10 log10(1 / MSE)                       for images in [0, 1]
    SSIM = ((2 mu_x mu_y + C1)(2 s_xy + C2)) / ((mu_x^2 + mu_y^2 + C1)(s_x^2 + s_y^2 + C2))

with local means, variances and covariance from a Gaussian window (sigma 1.5), C1 = 0.01^2,
C2 = 0.03^2, averaged over the colour channels and the mask. With a mask, only the mask's
bounding box and the window's radius around it are filtered: the same values at the mask's
pixels as over the whole image.
"""

from __future__ import annotations

import cv2
import numpy as np

WINDOW_RADIUS = 5  # px: the 11 x 11 Gaussian window's


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB of two float images in [0, 1] over ``mask`` (all pixels by default); only
    the mask's pixels are converted to float64."""
    a, b = np.asarray(a), np.asarray(b)
    colour = a.ndim == 3
    if mask is not None:
        a, b = a[mask], b[mask]
    diff = (np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2
    if colour:
        diff = diff.mean(axis=-1)
    mse = diff.mean()
    return float(10.0 * np.log10(1.0 / max(mse, 1e-12)))


def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean SSIM of two float images in [0, 1] over ``mask``."""
    if mask is not None and mask.any():
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        y0, x0 = max(0, rows[0] - WINDOW_RADIUS), max(0, cols[0] - WINDOW_RADIUS)
        y1, x1 = rows[-1] + WINDOW_RADIUS + 1, cols[-1] + WINDOW_RADIUS + 1
        a, b, mask = a[y0:y1, x0:x1], b[y0:y1, x0:x1], mask[y0:y1, x0:x1]
    a = np.atleast_3d(np.asarray(a, np.float64))
    b = np.atleast_3d(np.asarray(b, np.float64))
    c1, c2 = 0.01**2, 0.03**2

    def blur(x):
        return cv2.GaussianBlur(x, (2 * WINDOW_RADIUS + 1,) * 2, 1.5)

    maps = []
    for k in range(a.shape[2]):
        x, y = a[..., k], b[..., k]
        mx, my = blur(x), blur(y)
        vx = blur(x * x) - mx * mx
        vy = blur(y * y) - my * my
        cxy = blur(x * y) - mx * my
        maps.append(((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2)))
    s = np.mean(maps, axis=0)
    return float(s[mask].mean() if mask is not None else s.mean())
