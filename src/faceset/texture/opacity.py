"""Where the photo's own frame shows the head better than the model: the texture's opacity.

Behind a rendered head the dataset can draw the photo as photographed, meshed on the fitted
head (``background: original``, dataset/meshing.py): the hair, ears and neck beyond the model
turn with it. On the model itself, what the photo did not see (the sides and back of the
scalp, the sides of the neck, what lies behind a narrow neck or a head of hair) holds only a
fill (fill.py: the mean of the photo's hair or skin), which a turned view shows as a flat pale
band along the head's outline, lighter than the photo's hair beside it. Where the photo saw
the surface only edge-on, its texture is a smear of the pixels at the outline. Over the
meshed photo those texels are better left transparent: the photo's own pixels beside the
head show through, moved with the head.

Per covered texel t:

    o_t = max(F_t, s_t, s_mirror(t)),   s_t = clamp((c_t - C_0) / (C_1 - C_0), 0, 1) [seen_t]

with c_t the cosine between its normal and the direction to the camera in the photo
(projection.py), seen_t whether the photo showed it (visible, in the head's region, not a
glasses frame nor clothing), ``C_0`` and ``C_1`` the cosines at which a texel starts to
count and counts fully, mirror(t) its mirror texel (fill.py: a turned photo's far cheek is
the near one's), and F_t 1 on the face itself (within the hull of the 68 landmarks seen from
the front, on the front of the head, not the neck behind the jaw: clothing.py) and on the
eyes, teeth and mouth: there the model is
the face and the frame behind it another view of the same face. The map is softened by a
normalised Gaussian over the covered texels (a texel's neighbours on its own UV chart), so
that a depth test's hard edge does not show as a stair-stepped outline.

Below the chin the map fades out toward the mesh's open border at the bottom of the neck:

    o_t <- o_t * clamp((y_t - y_border) / (y_chin - y_border), 0, 1)^FADE_POWER,

with y_t the texel's height on the mean head, y_chin the chin's (landmark 8) and y_border the
neck's lowest point. The photo's neck and collar below the chin are the body's, which turns
less than the head (dataset/meshing.py); an opaque model neck cut off at its border showed as
a tear across the throat where the turned neck met the photo's.

Used only over the meshed photo as photographed: over another background the whole head is
drawn (``FaceAsset.opacity``).

Under a given light the frame is relit (dataset/background.py), a poor stand-in for the head
it did not see, so the head is drawn whole but where the photo's own pixel of a texel is
better than the model:

    o^L_t = (1 - (1 - f_t) b_t) (1 - e_t),

with f_t the neck's fade above, b_t 1 where the photo itself saw the texel (not through the
mirror; edge-on too, as the fade takes o to 0 there whatever s), and e_t the texels the photo
saw but not as skin on the ears and the sides of the neck (ears.py, clothing.py: hair over
the ears or hanging beside the neck, a collar's edge; on the ears the share of such texels
around, so that the back of a hair-covered ear goes with its front), b and e softened as o
is. On the scalp o^L is at most o: the scalp the photo did not see holds only the hair's
fill (a flat cap, paler than the hair beside it under a lamp), and the frame's own hair,
relit by the outline's normals, shows there instead, as over the frame as photographed.
Inside the fitted silhouette the meshed frame carries each pixel's surface point
(dataset/meshing.py), so what shows through a texel in any view is the photo's own pixel of
that texel: below the chin the photo's neck and collar (no tear across the throat), over a
hair-covered ear or beside the neck the hair. Where the person's neck is narrower than the
model's, the texels beside it saw the room, which is not in the head region, b = 0, and the
model's neck hides it.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..model.morphable import MorphableModel
from .atlas import TexelMap
from .fill import at_mirror
from .hair import in_hull

FACING_FROM = 0.1  # cos 84 degrees: seen more edge-on than this, a texel is the frame's
FACING_FULL = 0.3  # cos 73 degrees: seen at least this squarely, it is fully the model's
SOFTEN_SIGMA = 1.5  # texels of a 512 px tile (scaled with the tile size)
FADE_POWER = 1.0  # the neck's fade toward its border (module docstring)
EAR_SPREAD = 12.0  # texels of a 512 px tile: the ears' hidden share is taken over this


def face_texels(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) bool: the covered texels of the face proper (F of the module docstring), from
    the texels' ``points`` on the mean head: inside the hull of the landmarks seen from the
    front and in front of the jaw's ends (landmarks 0 and 16); none without landmarks."""
    if model.landmarks is None:
        return np.zeros(texels.shape, bool)
    marks = model.mean[model.landmarks].astype(np.float64)
    inside = in_hull(marks[:, :2], points[..., :2])
    with np.errstate(invalid="ignore"):
        front = points[..., 2] > marks[[0, 16], 2].mean()
    return texels.covered & inside & front


def neck_fade(texels: TexelMap, model: MorphableModel, points: np.ndarray) -> np.ndarray:
    """(H, W) float32 factor of the neck's fade (module docstring) from the texels' ``points``
    on the mean head: 1 above the chin, falling to 0 at the neck's lowest point; 1 everywhere
    without landmarks."""
    fade = np.ones(texels.shape, np.float32)
    if model.landmarks is None:
        return fade
    chin = float(model.mean[model.landmarks[8], 1])
    border = float(model.mean[:, 1].min())
    if chin - border <= 0:
        return fade
    with np.errstate(invalid="ignore"):
        t = np.clip((points[..., 1] - border) / (chin - border), 0.0, 1.0) ** FADE_POWER
    fade[texels.covered] = np.nan_to_num(t[texels.covered], nan=1.0)
    return fade


def texture_opacity(
    texels: TexelMap,
    facing: np.ndarray,
    seen: np.ndarray,
    mirror: np.ndarray,
    opaque: np.ndarray,
    fade: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) float32 opacity o of the module docstring, from each texel's ``facing`` cosine
    c (H, W), whether the photo ``seen`` it (H, W bool), its ``mirror`` texel (H, W flat
    index, -1: none), the texels that are always ``opaque`` (H, W bool: F) and the neck's
    ``fade`` (H, W, :func:`neck_fade`; None: none)."""
    covered = texels.covered
    sight = np.where(
        seen, np.clip((facing - FACING_FROM) / (FACING_FULL - FACING_FROM), 0, 1), 0.0
    ).astype(np.float32)
    opacity = np.maximum(np.maximum(sight, at_mirror(sight, mirror)), opaque)
    soft = _softened(opacity, texels)
    if fade is not None:
        soft = soft * fade
    return np.where(covered, np.clip(soft, 0.0, 1.0), 0.0).astype(np.float32)


def lit_opacity(
    texels: TexelMap,
    fade: np.ndarray,
    seen: np.ndarray,
    hidden: np.ndarray,
    ears: np.ndarray,
    scalp: np.ndarray,
    opacity: np.ndarray,
) -> np.ndarray:
    """(H, W) float32 opacity o^L over the frame relit (module docstring) from the neck's
    ``fade`` (:func:`neck_fade`), the texels the photo itself saw (``seen``, H, W bool: not
    through the mirror; b), the ``hidden`` texels (H, W bool: seen, but not skin: hair over
    the ears or beside the neck) and the ``ears`` (H, W bool, ears.py): b and e softened by
    the same normalised Gaussian, e on the ears the hidden share of their seen texels over
    ``EAR_SPREAD`` (so that the back of a hair-covered ear goes with its front); on the
    ``scalp`` (H, W bool) at most the ``opacity`` over the frame as photographed
    (:func:`texture_opacity`), blended in by the softened scalp mask; 0 off the covered
    texels."""
    covered = texels.covered
    b = _softened((seen & covered).astype(np.float32), texels)
    e = _softened((hidden & covered).astype(np.float32), texels)
    on_ears = ears & covered
    if on_ears.any():
        spread = EAR_SPREAD * texels.size / 512
        seen_ears = (on_ears & seen).astype(np.float32)
        share = cv2.GaussianBlur((hidden & on_ears).astype(np.float32), (0, 0), spread)
        share /= np.maximum(cv2.GaussianBlur(seen_ears, (0, 0), spread), 1e-6)
        e = np.where(on_ears, np.maximum(e, np.clip(share, 0.0, 1.0)), e)
    o = (1.0 - (1.0 - fade) * b) * (1.0 - e)
    on_scalp = _softened((scalp & covered).astype(np.float32), texels)
    o = o * (1.0 - on_scalp) + np.minimum(o, opacity) * on_scalp
    return np.where(covered, np.clip(o, 0.0, 1.0), 0.0).astype(np.float32)


def _softened(values: np.ndarray, texels: TexelMap) -> np.ndarray:
    """``values`` (H, W) smoothed by a Gaussian of ``SOFTEN_SIGMA`` texels of a 512 px tile,
    normalised over the covered texels (a texel's neighbours on its own UV chart)."""
    sigma = SOFTEN_SIGMA * texels.size / 512
    weight = texels.covered.astype(np.float32)
    return cv2.GaussianBlur(values * weight, (0, 0), sigma) / np.maximum(
        cv2.GaussianBlur(weight, (0, 0), sigma), 1e-6
    )
