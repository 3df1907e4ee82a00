"""Hair on the scalp: the photo's hair stays where it was seen and continues, in hair colour
rather than skin, over the part of the scalp the photo did not see, up to a plausible hairline.

1. **Scalp** (once per model): the texels whose surface point on the mean head lies above the
   hairline, a plane across the head through a front point ``HAIRLINE_FRONT`` brow-to-nose-tip
   heights above the brows (at the brows' depth) and a back point ``HAIRLINE_BACK`` of those
   heights below the nose tip (at the back of the head): the forehead is about one
   brow-to-nose-tip height tall and the nape's hairline lies about at the mouth's level
   (the landmark vertices of the model give the heights).
2. **Skin colour** (once per model, the texels; per photo, their colours): a robust model in CIE
   Lab of the albedo (de-lit: the photo's shading would widen it to cover dark hair) of the seen
   cheek texels, those whose mean-head point lies, seen from the front, within the hull of the
   lower eyelids, the nostrils and the cheek points halfway from the jaw to the nose tip (not
   the forehead, which often holds a fringe, nor the jaw, which may hold a beard); median and
   median absolute deviation per channel, robust to the nostrils' and eyelids' shadows that
   widen a plain covariance until it covers dark hair.
3. **Hair**: a seen scalp texel whose albedo lies farther than ``HAIR_DISTANCE`` from the skin
   model. The person has hair when at least ``MIN_HAIR_FRACTION`` of the seen scalp is hair
   (a bald head keeps its skin).
4. **Hair beyond the outline**: where the fitted head is smaller than the person's hair
   (short hair over a skull the model draws lower), the photo's hair lies outside the fitted
   silhouette, in the head region above its top between the brows' outer ends, and what the
   seen scalp shows is the
   forehead up to the model's outline: a head of short hair counted as bald. Those pixels,
   taken to albedo by the seen scalp's own ratio of albedo to photo colour (the shading
   there, per channel: a = c median(a_s / c_s)), are hair when at least
   ``MIN_HAIR_FRACTION`` of them (and ``MIN_SKIN_SAMPLES`` or more) are not skin by the
   same test and they run across ``HAIR_ACROSS`` of the columns between the brows' ends (hair
   on top spans the head; a second person's head beside it does not); their median is then
   the hair's colour for the unseen scalp.
5. **Continuation** (in ``extract``): the unseen scalp is push-pull filled from the hair texels
   only (with none seen on the scalp, the hair beyond the outline), the rest of the unseen
   skin from the skin texels only (hair no longer tints the neck and ears, nor skin the back
   of a head of hair).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap

HAIRLINE_FRONT = 1.0  # brow-to-nose-tip heights above the brows
HAIRLINE_BACK = 0.5  # brow-to-nose-tip heights below the nose tip
MIN_SIGMA = 1.0  # Lab units: the skin model's narrowest spread
HAIR_DISTANCE = 4.0
MIN_HAIR_FRACTION = 0.3
MIN_SKIN_SAMPLES = 50
HAIR_ACROSS = 0.5  # of the columns between the brows' ends: hair on top spans the head


def scalp_and_cheeks(
    texels: TexelMap, model: MorphableModel, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool masks of the covered texels above the model's hairline (step 1) and of
    its cheeks (step 2), from the texels' ``points`` on the mean head; both empty when the
    model has no landmarks."""
    none = np.zeros(texels.shape, bool)
    if model.landmarks is None:
        return none, none
    marks = model.mean[model.landmarks].astype(np.float64)
    brow, nose_tip = marks[17:27].mean(axis=0), marks[30]
    height = brow[1] - nose_tip[1]
    front = np.array([brow[1] + HAIRLINE_FRONT * height, brow[2]])  # (y, z)
    back = np.array([nose_tip[1] - HAIRLINE_BACK * height, model.mean[:, 2].min()])
    y, z = points[..., 1], points[..., 2]
    slope = (front[0] - back[0]) / (front[1] - back[1])
    with np.errstate(invalid="ignore"):
        scalp = texels.covered & (y > back[0] + slope * (z - back[1]))
    # the cheeks, seen from the front (x, -y as image coordinates), on the front of the head
    pairs = ((1, 30), (2, 30), (15, 30), (14, 30))
    hull = np.concatenate(
        [marks[36:48], marks[31:36], [(marks[a] + marks[b]) / 2 for a, b in pairs]]
    )
    eyes = [marks[36:42], marks[42:48]]
    inside = in_hull(hull[:, :2], points[..., :2]) & ~_inside_any(eyes, points[..., :2])
    cheeks = texels.covered & inside & (z > marks[[0, 16], 2].mean())
    return scalp, cheeks


def in_hull(polygon: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Whether points xy (..., 2) lie in the convex hull of ``polygon`` (P, 2) (NaN: no)."""
    hull = cv2.convexHull(polygon.astype(np.float32))
    flat = np.nan_to_num(xy.reshape(-1, 2), nan=1e9).astype(np.float32)
    edges = np.roll(hull[:, 0], -1, axis=0) - hull[:, 0]
    cross = edges[:, 0] * (flat[:, None, 1] - hull[None, :, 0, 1]) - edges[:, 1] * (
        flat[:, None, 0] - hull[None, :, 0, 0]
    )
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return inside.reshape(xy.shape[:-1])


def _inside_any(polygons, xy: np.ndarray) -> np.ndarray:
    return np.any([in_hull(p[:, :2], xy) for p in polygons], axis=0)


def lab(rgb: np.ndarray) -> np.ndarray:
    """CIE Lab (M, 3), L in 0-100, of RGB colours in [0, 1] (..., 3)."""
    rgb = np.clip(np.ascontiguousarray(rgb, np.float32), 0.0, 1.0).reshape(-1, 1, 3)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float64)


def skin_distance(skin: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """Distance (M,) of RGB ``colours`` (M, 3) from the RGB ``skin`` samples (S, 3) in Lab, in
    robust standard deviations (step 2): sqrt(sum_c ((x_c - median_c) / (1.4826 MAD_c))^2);
    +inf when there are too few samples to model."""
    if len(skin) < MIN_SKIN_SAMPLES:
        return np.full(len(colours), np.inf)
    skin = lab(skin)
    median = np.median(skin, axis=0)
    sigma = np.maximum(1.4826 * np.median(np.abs(skin - median), axis=0), MIN_SIGMA)
    return np.sqrt((((lab(colours) - median) / sigma) ** 2).sum(axis=1))


def hair_texels(
    albedo: np.ndarray, seen: np.ndarray, scalp: np.ndarray, cheeks: np.ndarray
) -> np.ndarray:
    """(H, W) bool: the seen scalp texels of hair (step 3), none when the person has too little
    hair seen to continue (``MIN_HAIR_FRACTION``)."""
    candidates = seen & scalp
    hair = np.zeros(seen.shape, bool)
    if not candidates.any():
        return hair
    hair[candidates] = skin_distance(albedo[seen & cheeks], albedo[candidates]) > HAIR_DISTANCE
    if hair.sum() < MIN_HAIR_FRACTION * candidates.sum():
        hair[:] = False
    return hair


def beyond_outline(
    photo: np.ndarray, region: np.ndarray, silhouette: np.ndarray, landmarks: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    """The ``photo``'s colours (M, 3) (float RGB) in its head ``region`` above the fitted
    ``silhouette`` (both (H, W) bool), in the columns between the brows' outer ends (the 68
    ``landmarks``' 17 and 26), their columns (M,) and how many columns that span holds: the
    hair on top of the head beyond the model's outline (step 4), not what lies beside the
    head (a second person, a collar, hair falling past the ears)."""
    marks = np.asarray(landmarks, float)
    h, w = silhouette.shape
    left, right = sorted((marks[17, 0], marks[26, 0]))
    cols = np.arange(w)
    span = (cols >= left) & (cols <= right) & silhouette.any(axis=0)
    top = np.where(span, silhouette.argmax(axis=0), 0)  # the outline's first row per column
    above = region & (np.arange(h)[:, None] < top[None, :])
    return photo[above], np.nonzero(above)[1], int(span.sum())


def hair_beyond(
    skin: np.ndarray,
    beyond: tuple[np.ndarray, np.ndarray, int],
    scalp_albedo: np.ndarray,
    scalp_colour: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """(photo colour (3,), albedo (3,)) of the hair beyond the outline (step 4): ``beyond``
    from :func:`beyond_outline`, its colours taken to albedo by the seen scalp texels' median
    ratio of ``scalp_albedo`` to ``scalp_colour`` (S, 3) and tested against the ``skin``
    albedo samples (the seen cheeks); None when too few of them are hair, or the hair does not
    run across at least ``HAIR_ACROSS`` of the columns above the head (a patch at one side is
    something beside the head, not hair on it)."""
    colours, columns, span = beyond
    if len(colours) < MIN_SKIN_SAMPLES or len(scalp_albedo) == 0:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.nanmedian(np.where(scalp_colour > 0, scalp_albedo / scalp_colour, np.nan), 0)
    if not np.all(np.isfinite(ratio)):
        return None
    albedo = np.clip(colours * ratio, 0.0, 1.0)
    hair = skin_distance(skin, albedo) > HAIR_DISTANCE
    if hair.sum() < max(MIN_SKIN_SAMPLES, MIN_HAIR_FRACTION * len(colours)):
        return None
    if len(np.unique(columns[hair])) < HAIR_ACROSS * span:
        return None
    return np.median(colours[hair], axis=0), np.median(albedo[hair], axis=0)
