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
3. **Under the jaw** (once per model): the covered texels whose mean-head point, seen from the
   front, lies below the jaw line (landmarks 2 to 14, the chin between) or less than
   ``JAW_BAND`` brow-to-nose-tip heights above it, in front of the neck's back: the jaw's
   lower edge, its underside and the throat, where a fitted jaw a little wider or lower than
   the person's samples the collar, the shirt or the wall below the chin (a bright ribbon
   round the lower face in every turned view). There a texel counts as clothing when it is
   not skin (``CLOTHING_DISTANCE``) and not darker than the skin by more than
   ``DARK_KEEP`` of its spread in lightness: a white or coloured collar goes, a beard or the
   jaw's shadow stays. This test takes the photo's own colours (the texture, not the
   albedo): where the fitted light barely reaches the jaw's underside, the de-lit albedo
   comes out lighter than the cheeks' although the photo shows it darker.
"""

from __future__ import annotations

import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap
from .hair import lab, skin_distance

CLOTHING_DISTANCE = 6.0
JAW_BAND = 0.2  # brow-to-nose-tip heights above the jaw line (step 3)
DARK_KEEP = 2.0  # robust spreads of lightness below the skin's median: kept (step 3)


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
    albedo: np.ndarray, seen: np.ndarray, region: np.ndarray, cheeks: np.ndarray
) -> np.ndarray:
    """(H, W) bool: the seen texels of ``region`` that are not skin (step 2: the neck; the
    ears, ears.py, take the same test)."""
    candidates = seen & region
    clothing = np.zeros(seen.shape, bool)
    if candidates.any():
        distance = skin_distance(albedo[seen & cheeks], albedo[candidates])
        clothing[candidates] = np.isfinite(distance) & (distance > CLOTHING_DISTANCE)
    return clothing


def under_jaw_texels(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) bool: the covered texels under the jaw line (step 3), from the texels' ``points``
    on the mean head; none without landmarks."""
    if model.landmarks is None:
        return np.zeros(texels.shape, bool)
    marks = model.mean[model.landmarks].astype(np.float64)
    height = marks[17:27, 1].mean() - marks[30, 1]
    jaw = marks[2:15]
    order = np.argsort(jaw[:, 0])
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    with np.errstate(invalid="ignore"):
        line = np.interp(x, jaw[order, 0], jaw[order, 1])
        within = (x >= jaw[:, 0].min()) & (x <= jaw[:, 0].max())
        below = within & (y < line + JAW_BAND * height) & (z > marks[[4, 12], 2].mean())
    return texels.covered & below


def collar_texels(
    colour: np.ndarray, seen: np.ndarray, under_jaw: np.ndarray, cheeks: np.ndarray
) -> np.ndarray:
    """(H, W) bool: the seen texels under the jaw whose ``colour`` (H, W, 3: the photo's, as
    lit) is not skin and not darker than the cheeks' (step 3)."""
    candidates = seen & under_jaw
    collar = np.zeros(seen.shape, bool)
    skin = colour[seen & cheeks]
    if not candidates.any() or len(skin) == 0:
        return collar
    distance = skin_distance(skin, colour[candidates])
    lightness = lab(colour[candidates])[:, 0]
    skin_l = lab(skin)[:, 0]
    median = np.median(skin_l)
    spread = max(1.4826 * float(np.median(np.abs(skin_l - median))), 1.0)
    dark = lightness < median - DARK_KEEP * spread
    collar[candidates] = np.isfinite(distance) & (distance > CLOTHING_DISTANCE) & ~dark
    return collar
