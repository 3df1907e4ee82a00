"""hsi_to_rgb (image/hsi.py): one sector formula a pixel, the same values as evaluating every
sector's formula everywhere and picking each pixel's."""

from __future__ import annotations

import numpy as np

from faceset.image.hsi import _sector, hsi_to_rgb, rgb_to_hsi, transform_hsi


def _every_sector(hsi: np.ndarray) -> np.ndarray:
    """The inverse evaluated as the three sectors' formulas over every pixel, each pixel
    taking its own sector's (the reference)."""
    h, s, i = hsi[..., 0] % 360.0, np.clip(hsi[..., 1], 0, 1), hsi[..., 2]
    rgb = np.zeros(hsi.shape)
    for k, (primary, low, rest) in enumerate(((0, 2, 1), (1, 0, 2), (2, 1, 0))):
        in_sector = (h >= 120.0 * k) & (h < 120.0 * (k + 1))
        high_v, low_v, rest_v = _sector(h - 120.0 * k, s, i)
        rgb[..., primary] = np.where(in_sector, high_v, rgb[..., primary])
        rgb[..., low] = np.where(in_sector, low_v, rgb[..., low])
        rgb[..., rest] = np.where(in_sector, rest_v, rgb[..., rest])
    return np.clip(rgb, 0.0, 1.0)


def test_one_sector_a_pixel_is_every_sector_bit_for_bit():
    """Random colours, a population's colour transforms of them (hues past 360 and below 0)
    and the sector boundaries themselves: equal to the reference exactly."""
    rng = np.random.default_rng(0)
    rgb = rng.uniform(0, 1, (500, 3))
    params = np.concatenate(
        [rng.normal(0, 40, (8, 1, 1)), rng.uniform(0.5, 1.5, (8, 1, 1)), np.zeros((8, 1, 4))],
        axis=2,
    )
    params[..., 3] = params[..., 5] = 1.0
    hsi = transform_hsi(rgb_to_hsi(rgb)[None], params)
    edges = np.array([[h, 0.5, 0.4] for h in (0.0, 120.0, 240.0, 360.0, -120.0, 119.999999)])
    for values in (hsi, edges):
        assert np.array_equal(hsi_to_rgb(values), _every_sector(values))
    # the boundaries fall in the sector they open: h = 120 is green's primary, not red's
    assert np.allclose(hsi_to_rgb(np.array([120.0, 1.0, 1 / 3])), [0, 1, 0])
