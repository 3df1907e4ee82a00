"""The ears: what the photo shows where the model's ears are, when it is not skin, is not the
ear. Hair falling over the ears, the wall seen past a head whose ears lie closer to the skull
than the model's, or a collar seen at a grazing angle then turns with the head as a pale or
dark, oversized ear in every turned view; such texels count as unseen and are filled from the
person's skin (the skin's colour on the model's ear, not the wall's).

1. **Ears** (once per model): the covered texels whose surface point on the mean head lies
   sideways beyond the jaw's ends (|x| more than ``OUTSIDE_JAW`` times the mean |x| of
   landmarks 0 and 16), in height between ``MARGIN`` brow-to-nose-base heights below the
   nose's base (landmark 33) and as much above the brows (landmarks 17-26), and in depth from
   ``FRONT`` of those heights in front of the jaw's ends to ``BACK`` behind them: the ear, not
   the cheek in front of it nor the back of the head.
2. **Not skin**: a seen ear texel whose albedo lies farther than ``clothing.CLOTHING_DISTANCE``
   robust standard deviations from the cheeks' skin (the skin model of hair.py, the neck's
   test: an ear is often redder and more shadowed than the cheeks, so the lenient one).
"""

from __future__ import annotations

import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap

OUTSIDE_JAW = 1.05
MARGIN = 0.3  # brow-to-nose-base heights below the nose's base and above the brows
FRONT = 0.15  # brow-to-nose-base heights in front of the jaw's ends
BACK = 0.55  # brow-to-nose-base heights behind the jaw's ends


def ear_texels(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) bool: the covered texels of the ears (step 1), from the texels' ``points`` on the
    mean head; none without landmarks."""
    return texels.covered & on_ears(model, points)


def on_ears(model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(...) bool: which ``points`` (..., 3) on the model's mean head lie on its ears (step 1;
    NaN: no); none without landmarks."""
    if model.landmarks is None:
        return np.zeros(points.shape[:-1], bool)
    marks = model.mean[model.landmarks].astype(np.float64)
    jaw_x = np.abs(marks[[0, 16], 0]).mean()
    jaw_z = marks[[0, 16], 2].mean()
    brow_y, base_y = marks[17:27, 1].mean(), marks[33, 1]
    height = brow_y - base_y
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    with np.errstate(invalid="ignore"):
        return (
            (np.abs(x) > OUTSIDE_JAW * jaw_x)
            & (y < brow_y + MARGIN * height)
            & (y > base_y - MARGIN * height)
            & (z < jaw_z + FRONT * height)
            & (z > jaw_z - BACK * height)
        )
