"""The HSI colour space (sec 5.1.3) and its inverse, and the paper's colour transform.

Forward (Gonzalez & Woods, the formulas of sec 5.1.3), for RGB in [0, 1]:

    i = (R + G + B) / 3
    s = 1 - min(R, G, B) / i
    h = acos( ((R - G) + (R - B)) / 2 / sqrt((R - G)^2 + (R - B)(G - B)) ),  h = 360 - h if B > G

with h in degrees [0, 360), s and i in [0, 1]. The inverse works per 120-degree sector; in the
red-green sector (0 <= h < 120): B = i (1 - s), R = i (1 + s cos h / cos(60 - h)),
G = 3 i - (R + B), and the other sectors rotate the roles of R, G, B.

The colour transform of sec 5.1.3 adjusts each channel by an offset and an amplifier,
H' = (H + o_h) a_h, S' = (S + o_s) a_s, I' = (I + o_i) a_i (hue wrapped to [0, 360)).
"""

from __future__ import annotations

import numpy as np

from ..scene import ColourTransform

EPS = 1e-8


def rgb_to_hsi(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) RGB in [0, 1] -> (..., 3) HSI: hue in degrees, saturation and intensity in
    [0, 1]. Grey pixels (s = 0) get hue 0."""
    rgb = np.asarray(rgb, dtype=np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    i = (r + g + b) / 3.0
    s = np.where(i > EPS, 1.0 - np.minimum(np.minimum(r, g), b) / np.maximum(i, EPS), 0.0)
    num = 0.5 * ((r - g) + (r - b))
    den = np.sqrt((r - g) ** 2 + (r - b) * (g - b))
    h = np.degrees(np.arccos(np.clip(num / np.maximum(den, EPS), -1.0, 1.0)))
    h = np.where(b > g, 360.0 - h, h)
    h = np.where(den > EPS, h, 0.0)
    return np.stack([h % 360.0, s, i], axis=-1)


def _sector(h, s, i):
    """Primary (boosted) and secondary channel values within one 120-degree sector."""
    low = i * (1.0 - s)
    high = i * (1.0 + s * np.cos(np.radians(h)) / np.cos(np.radians(60.0 - h)))
    return high, low, 3.0 * i - (high + low)


def hsi_to_rgb(hsi: np.ndarray) -> np.ndarray:
    """The inverse of :func:`rgb_to_hsi` (RGB clipped to [0, 1]): each pixel's sector k
    (120 k <= h < 120 (k + 1)) and that sector's formulas at h - 120 k, once a pixel; the
    boosted channel is R, G, B in sectors 0, 1, 2, the low one B, R, G."""
    hsi = np.asarray(hsi, dtype=np.float64)
    h, s, i = hsi[..., 0] % 360.0, np.clip(hsi[..., 1], 0, 1), hsi[..., 2]
    sector = (h >= 120.0).astype(np.int64) + (h >= 240.0)
    high, low, rest = _sector(h - 120.0 * sector, s, i)
    first, second = sector == 0, sector == 1
    rgb = np.stack(
        [
            np.where(first, high, np.where(second, low, rest)),
            np.where(first, rest, np.where(second, high, low)),
            np.where(first, low, np.where(second, rest, high)),
        ],
        axis=-1,
    )
    return np.clip(rgb, 0.0, 1.0)


def transform_hsi(hsi: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The sec 5.1.3 transform of HSI values (..., 3) by parameter vectors (..., 6) ordered
    (hue offset, hue gain, saturation offset, saturation gain, intensity offset, gain);
    both broadcast, so a population (P, 1, 6) transforms pixels (M, 3) into (P, M, 3)."""
    p = np.asarray(params, dtype=np.float64)
    h = ((hsi[..., 0] + p[..., 0]) * p[..., 1]) % 360.0
    s = np.clip((hsi[..., 1] + p[..., 2]) * p[..., 3], 0.0, 1.0)
    i = np.clip((hsi[..., 2] + p[..., 4]) * p[..., 5], 0.0, None)
    return np.stack([h, s, i], axis=-1)


def apply_colour_transform(rgb: np.ndarray, transform: ColourTransform) -> np.ndarray:
    """Colours after the offset/amplifier transform of sec 5.1.3, applied in HSI."""
    if transform.is_identity:
        return np.asarray(rgb, dtype=np.float32)
    return hsi_to_rgb(transform_hsi(rgb_to_hsi(rgb), transform.as_vector())).astype(np.float32)
