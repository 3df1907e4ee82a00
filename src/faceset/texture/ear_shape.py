"""The ears' protrusion kept to what the photo shows.

No landmark lies on the ears, so the fit leaves them at the model's mean: where the person's
ears lie closer to the skull than the model's, a frontal photo shows
the wall past the model's ears and every turned view a wide, stuck-out ear. Seen against the
background, the person's ears bound the head region (texture/segment.py) at the ears' height;
the model's ears are pulled toward the skull until their outline is no wider than it.

1. **The ear** (once per model): the vertices of the whole ear (ears.ear_weight on the mean
   head, w), each moved in proportion to how far it stands out of the side of the skull,
   p = max(|x| - X_0, 0), X_0 = ``SKULL_SIDE`` times the mean |x| of the fitted jaw's ends
   (landmarks 0 and 16); vertices at or inside the skull's side, the 68 landmarks among them,
   do not move, and the weight's fade and p's zero at the root make the change continuous.
2. **The tuck** (:func:`tucked`): x' = x - sign(x) (1 - s) w p, the ear's protrusion scaled
   by s about the skull's side (the head's other vertices exactly as they were).
3. **The scale from the photo** (:func:`measure_tuck`): at the photo's pose, over the image
   rows of each ear (the middle half of its projected vertices), the median of how far the
   fitted silhouette (``mask``) reaches past the head region on that side, e (pixels,
   positive: the model is wider), against the ear's projected protrusion P (the outermost
   ear vertex's image distance from its foot on the skull's side): s_side = 1 - e / P,
   clamped to [``MIN_SCALE``, 1]; s the mean of the two sides. Not measured (s = 1) where the
   photo is turned more than ``MAX_YAW`` (an ear then lies inside the outline or behind the
   head), or where the head region reaches the photo's edge on that side. Hair over the ears
   widens the region (e < 0): the ears keep the model's size, and the opacity leaves them to
   the photo's hair (opacity.lit_opacity).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..geometry.projection import view
from ..model.morphable import MorphableModel
from ..scene import Scene
from .ears import ear_weight

SKULL_SIDE = 1.02  # times the fitted jaw's ends' |x|: the side of the skull at the ears
MIN_SCALE = 0.4  # the ears' protrusion is never scaled below this
MAX_YAW = 20.0  # degrees: beyond, the photo's outline at the ears' height is not both ears
EDGE = 2  # pixels: a head region this close to the photo's edge is cut off by it


@dataclass(frozen=True)
class EarTuck:
    """The scale s of the ears' protrusion (module docstring; 1: the model's ears)."""

    scale: float = 1.0


@functools.lru_cache(maxsize=4)
def _ear_weights(model: MorphableModel) -> np.ndarray:
    """(N,) float: the whole ear's weight of each vertex of ``model`` (step 1)."""
    return ear_weight(model, model.mean.astype(np.float64)).astype(np.float64)


def _skull_side(model: MorphableModel, vertices: np.ndarray) -> float:
    """X_0 of step 1 on the fitted ``vertices`` (N, 3)."""
    return SKULL_SIDE * float(np.abs(vertices[model.landmarks[[0, 16]], 0]).mean())


def tucked(model: MorphableModel, vertices: np.ndarray, tuck: EarTuck | None) -> np.ndarray:
    """The full model's ``vertices`` (N, 3) with the ears' protrusion scaled by the
    ``tuck`` (step 2; the same array where None, s = 1 or the model has no landmarks)."""
    if tuck is None or tuck.scale >= 1.0 or model.landmarks is None:
        return vertices
    w = _ear_weights(model)
    x = vertices[:, 0].astype(np.float64)
    out_of_skull = np.maximum(np.abs(x) - _skull_side(model, vertices), 0.0)
    moved = vertices.copy()
    moved[:, 0] = x - np.sign(x) * (1.0 - tuck.scale) * w * out_of_skull
    return moved


def measure_tuck(
    model: MorphableModel,
    vertices: np.ndarray,
    scene: Scene,
    region: np.ndarray,
    mask: np.ndarray,
) -> EarTuck:
    """The tuck of step 3 of the full model's fitted ``vertices`` (N, 3) under ``scene`` (the
    photo's camera and pose), from the photo's head ``region`` and the fitted silhouette
    ``mask`` (both H, W bool)."""
    if model.landmarks is None or abs(scene.pose.yaw) > MAX_YAW:
        return EarTuck()
    w = _ear_weights(model)
    skull = _skull_side(model, vertices)
    scales = []
    for side in (-1.0, 1.0):
        ear = (w >= 1.0) & (side * vertices[:, 0] > skull)
        if ear.sum() < 3:
            continue
        scale = _side_scale(vertices, ear, side, skull, scene, region, mask)
        if scale is not None:
            scales.append(scale)
    return EarTuck(float(np.mean(scales))) if scales else EarTuck()


def _side_scale(vertices, ear, side, skull, scene, region, mask) -> float | None:
    """s_side of step 3 for the ear of model side ``side`` (-1, 1; the vertices ``ear``),
    None where not measured."""
    points = vertices[ear].astype(np.float64)
    xy = view(points, scene.pose, scene.camera).xy
    top, bottom = np.percentile(xy[:, 1], [25, 75]).round().astype(int)
    height, width = region.shape
    rows = [y for y in range(max(top, 0), min(bottom, height - 1) + 1)]
    outer = points[np.argmax(side * points[:, 0])]
    foot = outer.copy()
    foot[0] = side * skull
    ends = view(np.stack([outer, foot]), scene.pose, scene.camera).xy
    reach = float(ends[0, 0] - ends[1, 0])  # image pixels, signed: the ear's outward direction
    if not rows or abs(reach) < 1.0:
        return None
    outward = np.sign(reach)
    excess = []
    for y in rows:
        m, r = np.nonzero(mask[y])[0], np.nonzero(region[y])[0]
        if not len(m) or not len(r):
            continue
        model_end = m.max() if outward > 0 else m.min()
        region_end = r.max() if outward > 0 else r.min()
        if region_end <= EDGE or region_end >= width - 1 - EDGE:
            return None  # the region is cut off by the photo's edge
        excess.append(outward * (model_end - region_end))
    if not excess:
        return None
    e = float(np.median(excess))
    return float(np.clip(1.0 - e / abs(reach), MIN_SCALE, 1.0))
