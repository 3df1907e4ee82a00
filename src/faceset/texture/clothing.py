"""Clothing beside the neck: what the photo shows on the sides of the neck that is not skin (a
collar's edge, the background seen past a narrow neck) belongs to the clothes, not to the
head, and must not turn with it; such texels count as unseen and are filled from the person's
skin.

1. **Neck** (once per model): the covered texels whose mean-head surface point lies between
   the jaw's ear-level points (landmarks 2 and 14) and the chin (landmark 8) in height and
   behind the jaw at the mouth's level (landmarks 4 and 12) in depth: the sides and back of
   the neck under the ears, which a turned head shows, and where a photo's collar or the
   background beside the neck is seen at a grazing angle. The throat and the shoulders below
   the chin keep what the photo shows there (its clothes, which the background plate
   continues).
2. **Clothing**: a seen neck texel whose albedo lies farther than ``CLOTHING_DISTANCE`` robust
   standard deviations from the cheeks' skin colour (the skin model of hair.py; more lenient
   than the hair test, since a neck is often darker than the cheeks).
"""

from __future__ import annotations

import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap
from .hair import skin_distance

CLOTHING_DISTANCE = 6.0


def neck_texels(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) bool: the covered texels of the neck (step 1), from the texels' ``points`` on the
    mean head; none without landmarks."""
    if model.landmarks is None:
        return np.zeros(texels.shape, bool)
    marks = model.mean[model.landmarks].astype(np.float64)
    y, z = points[..., 1], points[..., 2]
    with np.errstate(invalid="ignore"):
        behind_jaw = (
            (y < marks[[2, 14], 1].mean()) & (y > marks[8, 1]) & (z < marks[[4, 12], 2].mean())
        )
    return texels.covered & behind_jaw


def clothing_texels(
    albedo: np.ndarray, seen: np.ndarray, neck: np.ndarray, cheeks: np.ndarray
) -> np.ndarray:
    """(H, W) bool: the seen neck texels that are not skin (step 2)."""
    candidates = seen & neck
    clothing = np.zeros(seen.shape, bool)
    if candidates.any():
        distance = skin_distance(albedo[seen & cheeks], albedo[candidates])
        clothing[candidates] = np.isfinite(distance) & (distance > CLOTHING_DISTANCE)
    return clothing
