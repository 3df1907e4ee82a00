"""The ears: what the photo shows where the model's ears are, when it is not skin, is not the
ear; and where the photo did not see the ear squarely, the ear takes the person's skin colour.

Hair falling over the ears, the wall seen past a head whose ears lie closer to the skull
than the model's, or a collar seen at a grazing angle then turns with the head as a pale or
dark, oversized ear in every turned view; such texels count as unseen and are filled from the
person's skin (the skin's colour on the model's ear, not the wall's). A photo that faces the
ear edge-on (every frontal photo) sees it as a smear of the pixels along the head's outline:
de-lit by a shading that is small there, the smear comes out lighter and pinker than the
cheeks, rimmed with the wall, and a turned view shows it as a pale, pink ear.

1. **Ears** (once per model): the covered texels whose surface point on the mean head lies
   sideways beyond the jaw's ends (|x| more than ``OUTSIDE_JAW`` times the mean |x| of
   landmarks 0 and 16), in height between ``MARGIN`` brow-to-nose-base heights below the
   nose's base (landmark 33) and as much above the brows (landmarks 17-26), and in depth from
   ``FRONT`` of those heights in front of the jaw's ends to ``BACK`` behind them: the front of
   the ear, not the cheek in front of it nor the back of the head (the texels the hair test of
   step 2 looks at).
2. **Not skin**: a seen ear texel whose albedo lies farther than ``clothing.CLOTHING_DISTANCE``
   robust standard deviations from the cheeks' skin (the skin model of hair.py, the neck's
   test: an ear is often redder and more shadowed than the cheeks, so the lenient one).
3. **The whole ear** (once per model, :func:`ear_weight`): in the side plane (y, z) of the
   mean head, with h the brow-to-nose-base height, the ellipse r <= 1 of

       r^2 = ((y - y_33 - EAR_CENTRE[0] h) / (EAR_RADII[0] h))^2
             + ((z - z_jaw - EAR_CENTRE[1] h) / (R_z h))^2

   (R_z = ``EAR_RADII[1]`` behind the centre, ``EAR_FRONT_RADIUS`` in front of it: the ICT
   mean ear, its helix, concha and lobe, front and back, and the temple in front of it, on
   which a frontal photo smears the ear seen at the head's outline), beyond ``EAR_INSIDE`` times
   the jaw's |x|; its weight is 1 inside and falls linearly to 0 at r = ``EAR_BLEND`` and over
   the last ``EAR_INSIDE_RAMP`` of |x|, so that the ear's root blends into the head.
4. **The ear's colour** (:func:`ear_colour`): each texel's albedo becomes, in CIE Lab,

       c' = c + k (c_cheek - c),   k = w (1 - t),

   with c_cheek the median of the seen cheeks' albedo (lightness and chroma: the smear's own
   detail is streaks, not the ear's folds), w the weight of step 3 and t how far the photo is
   trusted on the ear: the facing cosine of a texel the photo saw as skin (itself or through
   the mirror), ramped from ``TRUST_FROM`` to ``TRUST_FULL`` and softened. An ear the photo
   saw squarely (a profile) keeps the photo's; one seen edge-on, hidden by hair or not seen
   takes the cheeks' colour, and the shading of the model's ear draws its folds.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap
from .fill import at_mirror
from .hair import lab

OUTSIDE_JAW = 1.05
MARGIN = 0.3  # brow-to-nose-base heights below the nose's base and above the brows
FRONT = 0.15  # brow-to-nose-base heights in front of the jaw's ends
BACK = 0.55  # brow-to-nose-base heights behind the jaw's ends
EAR_CENTRE = (0.24, -0.57)  # (above the nose's base, from the jaw's ends), in those heights
EAR_RADII = (0.46, 0.33)  # the ellipse's half axes (height, depth behind), in those heights
EAR_FRONT_RADIUS = 0.6  # its half axis in front of the centre: to the jaw's ends (the temple)
EAR_BLEND = 1.4  # the colour rule fades out between r = 1 and this
EAR_INSIDE = 0.85  # times the jaw's |x|: the whole ear lies beyond
EAR_INSIDE_RAMP = 0.1  # times the jaw's |x|: its weight ramps up over this below EAR_INSIDE
TRUST_FROM = 0.2  # facing cosine from which the photo's ear starts to count
TRUST_FULL = 0.45  # facing cosine from which it counts fully
TRUST_SIGMA = 3.0  # texels of a 512 px tile: the trust is softened by this Gaussian


def ear_texels(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) bool: the covered texels of the ears (step 1), from the texels' ``points`` on the
    mean head; none without landmarks."""
    return texels.covered & on_ears(model, points)


def _frame(model: MorphableModel) -> dict[str, float]:
    """The landmark measures steps 1 and 3 use on the mean head."""
    marks = model.mean[model.landmarks].astype(np.float64)
    brow_y, base_y = marks[17:27, 1].mean(), marks[33, 1]
    return {
        "jaw_x": float(np.abs(marks[[0, 16], 0]).mean()),
        "jaw_z": float(marks[[0, 16], 2].mean()),
        "brow_y": float(brow_y),
        "base_y": float(base_y),
        "height": float(brow_y - base_y),
    }


def on_ears(model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(...) bool: which ``points`` (..., 3) on the model's mean head lie on its ears (step 1;
    NaN: no); none without landmarks."""
    if model.landmarks is None:
        return np.zeros(points.shape[:-1], bool)
    f = _frame(model)
    height = f["height"]
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    with np.errstate(invalid="ignore"):
        return (
            (np.abs(x) > OUTSIDE_JAW * f["jaw_x"])
            & (y < f["brow_y"] + MARGIN * height)
            & (y > f["base_y"] - MARGIN * height)
            & (z < f["jaw_z"] + FRONT * height)
            & (z > f["jaw_z"] - BACK * height)
        )


def ear_weight(model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(...) float32 in [0, 1]: the whole ear's weight (step 3) of ``points`` (..., 3) on the
    model's mean head (NaN: 0); 0 everywhere without landmarks."""
    if model.landmarks is None:
        return np.zeros(points.shape[:-1], np.float32)
    f = _frame(model)
    height = f["height"]
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    dy = (y - f["base_y"] - EAR_CENTRE[0] * height) / (EAR_RADII[0] * height)
    dz = z - f["jaw_z"] - EAR_CENTRE[1] * height
    dz = dz / (np.where(dz > 0, EAR_FRONT_RADIUS, EAR_RADII[1]) * height)
    r = np.sqrt(dy**2 + dz**2)
    across = np.clip((EAR_BLEND - r) / (EAR_BLEND - 1.0), 0.0, 1.0)
    side = (np.abs(x) / f["jaw_x"] - (EAR_INSIDE - EAR_INSIDE_RAMP)) / EAR_INSIDE_RAMP
    weight = across * np.clip(side, 0.0, 1.0)
    return np.nan_to_num(weight, nan=0.0).astype(np.float32)


def ear_trust(
    texels: TexelMap, facing: np.ndarray, skin_seen: np.ndarray, mirror: np.ndarray
) -> np.ndarray:
    """(H, W) float32: t of step 4, how far the photo's own ear is trusted at each texel, from
    the photo's ``facing`` cosines (H, W), the texels it saw as skin (``skin_seen``, H, W bool)
    and the ``mirror`` texels (fill.mirror_texels)."""
    own = np.where(skin_seen, facing, 0.0).astype(np.float32)
    best = np.maximum(own, at_mirror(own, mirror))
    trust = np.clip((best - TRUST_FROM) / (TRUST_FULL - TRUST_FROM), 0.0, 1.0)
    return _smoothed(trust, texels, TRUST_SIGMA)


def ear_colour(
    albedo: np.ndarray,
    texels: TexelMap,
    weight: np.ndarray,
    trust: np.ndarray,
    cheeks: np.ndarray,
) -> np.ndarray:
    """The ``albedo`` (H, W, 3, RGB in [0, 1]) with the ears in the cheeks' colour (step 4):
    ``weight`` (H, W) the whole ear's (:func:`ear_weight`), ``trust`` (H, W) the photo's on
    the ear (:func:`ear_trust`), ``cheeks`` (H, W bool) the seen skin of the cheeks. Unchanged
    without cheeks or ears."""
    k = np.where(texels.covered, weight * (1.0 - trust), 0.0)
    on = k > 0
    if not on.any() or not cheeks.any():
        return albedo
    skin = np.median(lab(albedo[cheeks]), axis=0)
    now = lab(albedo[on])
    blended = now + k[on][:, None] * (skin - now)
    out = albedo.copy()
    out[on] = _rgb(blended)
    return out


def _rgb(colours: np.ndarray) -> np.ndarray:
    """RGB (M, 3) in [0, 1] of CIE Lab colours (M, 3), L in 0-100 (the inverse of hair.lab)."""
    lab32 = np.ascontiguousarray(colours, np.float32).reshape(-1, 1, 3)
    return np.clip(cv2.cvtColor(lab32, cv2.COLOR_LAB2RGB).reshape(-1, 3), 0.0, 1.0)


def _smoothed(values: np.ndarray, texels: TexelMap, sigma: float) -> np.ndarray:
    """``values`` (H, W) smoothed by a Gaussian of ``sigma`` texels of a 512 px tile,
    normalised over the covered texels (a texel's neighbours on its own UV chart)."""
    s = sigma * texels.size / 512
    w = texels.covered.astype(np.float32)
    blurred = cv2.GaussianBlur(values.astype(np.float32) * w, (0, 0), s)
    return blurred / np.maximum(cv2.GaussianBlur(w, (0, 0), s), 1e-6)
