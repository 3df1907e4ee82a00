"""Preprocessing of the input photo: anisotropic (Perona-Malik) diffusion (sec 5.1.4).

Diffusion smooths noise inside regions while keeping (even sharpening) the edges of eyes and
mouth, which a Gaussian blur would wash out (Fig 5.6). Perona & Malik (1990):

    dI/dt = div( g(|grad I|) grad I ),   g(s) = exp(-(s / K)^2)

discretised over the 4-neighbourhood with step ``alpha`` for ``iterations`` steps; OpenCV's
``ximgproc.anisotropicDiffusion`` implements exactly this on 8-bit colour images.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import ParameterError

DEFAULT_ITERATIONS = 20  # sec 5.1.4, Fig 5.6b


def anisotropic_diffusion(
    rgb: np.ndarray, iterations: int = DEFAULT_ITERATIONS, alpha: float = 0.1, k: float = 12.0
) -> np.ndarray:
    """Perona-Malik diffusion of an RGB uint8 image; ``iterations=0`` returns it unchanged.

    ``k`` is the edge threshold in grey levels (gradients well above it are kept), ``alpha``
    the time step (stable for <= 0.25 on the 4-neighbourhood).
    """
    if iterations < 0:
        raise ParameterError(f"diffusion iterations must be >= 0, got {iterations}")
    if not 0 < alpha <= 0.25:
        raise ParameterError(f"diffusion step must be in (0, 0.25], got {alpha}")
    if iterations == 0:
        return rgb
    return cv2.ximgproc.anisotropicDiffusion(np.ascontiguousarray(rgb), alpha, k, iterations)
