"""Glasses: found in the photo at the fitted landmarks and kept off the skin texture (glasses
are something to detect and reduce, not paint onto the skin).

A frame is a thin line, dark or bright, running around the eyes and over the nose bridge.
Everything happens in an aligned crop of the photo (the similarity that puts the eye centres
``CROP_EYE_DISTANCE`` px apart on a horizontal line), so the filters' sizes are fixed in units
of the eye distance D.

1. **Line response**: the morphological black-hat (closing minus image: dark structures) and
   top-hat (image minus opening: bright ones) of the grey crop with a line structuring element
   of length ``LINE_LENGTH`` D, taken at four orientations (0, 45, 90, 135 degrees), the
   strongest of them per pixel: a structure thinner than the line across its run responds
   (Soille, *Morphological Image Analysis*, 2003, ch. 4.5: top-hats with line segments for
   thin linear structures).
2. **Detection**: on the nose bridge (between the inner eye corners, below the brows, down to
   the middle of the nose) the response with the vertical line only (horizontal structures:
   a bridge crossing the nose), averaged along each row; the best row against the 90th
   percentile of the same response over the face (``image.face_mask.face_mask``: the
   photo's own contrast; at least ``MIN_SPREAD``). A bridge of
   glasses gives one row of strong response across the nose; a bare nose a weak one. The same
   below each eye (``RIM_BAND`` D under the lower lid, across the eye): the lower rims, the
   weaker eye's best row. Glasses when the bridge scores
   at least ``DETECTION_SCORE`` and the rims ``RIM_SCORE``: the thresholds lie between the
   scores of faces with and without glasses, and requiring the rims as well keeps strong side
   light, whose shadows around the nose can reach the bridge's threshold alone, from being
   taken for a frame (a false detection costs a slightly smoothed band around the eyes; the
   scores: docs/texture.md).
3. **Frame mask**: within the glasses zone (elliptic rings around the eyes, between
   ``RIM_INNER`` and 1 times the half-axes ``LENS_HALF_WIDTH`` x ``LENS_HALF_HEIGHT`` D, and a
   band ``BRIDGE_HALF_HEIGHT`` D about the bridge's row, inside the hull of the jaw and the
   brows), minus the eyes themselves (the eye outline widened by ``EYE_MARGIN`` D: lids and
   lashes), the brows and the nose off the bridge (its outline is a thin line too in a turned
   view), the pixels whose line response (all four orientations) exceeds
   ``FRAME_RESPONSE`` times its 90th percentile over the face, widened by one pixel of the
   crop (the bicubic sampling spreads a line), then mapped back to the photo.
4. **Frame outline**: the two lenses as mirrored superellipses about the eyes' midpoint,
   |x / a|^p + |y / b|^p = 1 (p 2: an ellipse, 4: a rounded rectangle), the ones along which
   the line response is strongest: an exhaustive search over the half-axes a, b (``LENS_A``,
   ``LENS_B`` D), the exponent (``LENS_P``) and the lens centres' offset from the eye centres
   (``LENS_DX``, ``LENS_DY`` D), among the lenses that hold the eye (its outline within
   ``EYE_INSIDE`` of the lens's level set) and leave the nose's bridge free (each inner edge at
   least ``BRIDGE_FREE`` D from the midline); the bridge joins the lenses' inner edges at the
   bridge's row. The outline's band (``OUTLINE_BAND`` D wide) joins the frame mask: a frame's
   faint stretches, which the response threshold misses, are not painted into the skin. Each
   outline point's strength is the largest line response within a pixel of it over the frame
   threshold of step 3, clipped to 1 and smoothed along the outline: 1 where a rim shows, near
   0 along a rimless lens's edge. The band counts over the brows too (only the eyes are kept
   out of it): a frame's top bar often runs along the brows, where step 3 leaves the brows'
   own dark line alone. The outline is what `dataset/worn_glasses.py` puts on the
   rendered head.
5. **Reduction** (in ``extract``): texels whose photo position falls on the frame mask are
   not sampled and count as unseen; they are inpainted in texture space from the texels
   around them (fill.inpaint: Telea's fast marching, which carries a brow's edge across a
   frame's top bar where a smooth fill would blur brow and skin into a grey band), not from
   the mirrored side, which a symmetric frame covers too (taking the mirror painted the
   other lens's tint and reflections into the gaps). The eyes' own texels
   (eyeballs, and the lids and lashes, which the mask leaves out) keep the photo.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..image.face_mask import face_mask
from ..image.io import to_float
from ..image.landmarks import eye_alignment

CROP_EYE_DISTANCE = 64.0  # px between the eye centres in the aligned crop
CROP_SIZE = 192  # px, the crop's side (eyes at its vertical third)
LINE_LENGTH = 0.12  # D: longer than a frame is thick, shorter than an eye or a brow is tall
DETECTION_SCORE = 1.05  # the bridge's best row response / the face's 90th percentile
LENS_HALF_WIDTH = 0.6  # D
LENS_HALF_HEIGHT = 0.42  # D
EYE_MARGIN = 0.07  # D
FRAME_RESPONSE = 1.5  # times the face's 90th percentile of the response
BROW_MARGIN = 0.1  # D below the inner brow ends
BRIDGE_HALF_HEIGHT = 0.08  # D about the bridge's row
MIN_SPREAD = 0.01  # grey levels: a face smoother than this has no contrast to compare with
RIM_BAND = (0.12, 0.45)  # D below the lower lids: where the lower rims lie
RIM_SCORE = 0.5  # the weaker lower rim's best row response / the face's 90th percentile
RIM_INNER = 0.55  # of the lens half-axes: the rims lie between this and the lens outline
LENS_A = np.arange(0.36, 0.63, 0.02)  # D: the lens half-widths tried (step 4)
LENS_B = np.arange(0.20, 0.47, 0.02)  # D: half-heights
LENS_P = (2.0, 2.5, 3.0, 4.0)  # superellipse exponents: an ellipse to a rounded rectangle
LENS_DX = np.arange(-0.08, 0.09, 0.02)  # D: the lens centre outward of the eye centre
LENS_DY = np.arange(-0.14, 0.15, 0.02)  # D: below it
LENS_POINTS = 96  # points along each lens outline
EYE_INSIDE = 0.6  # the eye outline's largest superellipse level inside its lens
BRIDGE_FREE = 0.06  # D: each lens's inner edge at least this far from the midline
OUTLINE_BAND = 0.05  # D: the outline's band added to the frame mask


@dataclass(frozen=True)
class Glasses:
    """What the photo shows of glasses."""

    score: float  # the bridge's detection score (step 2)
    rim_score: float  # the weaker lower rim's (step 2)
    detected: bool
    mask: np.ndarray  # (H, W) bool of the photo: the frame's pixels (empty when not detected)
    lenses: tuple[np.ndarray, ...] = ()  # two closed (K, 2) outlines in photo pixels (step 4)
    strength: tuple[np.ndarray, ...] = ()  # (K,) per outline point: how much frame shows there
    bridge: np.ndarray | None = None  # (2, 2): from the left lens's inner edge to the right's


def _alignment(landmarks: np.ndarray) -> np.ndarray:
    """The 2x3 similarity from the photo to the aligned crop (eyes level, at its upper third,
    ``CROP_EYE_DISTANCE`` apart)."""
    half = CROP_EYE_DISTANCE / 2
    return eye_alignment(
        landmarks, (CROP_SIZE / 2 - half, CROP_SIZE / 3), (CROP_SIZE / 2 + half, CROP_SIZE / 3)
    )


def _line_kernel(length: int, degrees: float) -> np.ndarray:
    k = np.zeros((length, length), np.uint8)
    c = (length - 1) / 2
    t = np.deg2rad(degrees)
    dx, dy = np.cos(t) * c, -np.sin(t) * c
    cv2.line(k, (round(c - dx), round(c - dy)), (round(c + dx), round(c + dy)), 1)
    return k


def line_response(grey: np.ndarray, length: int, angles=(0.0, 45.0, 90.0, 135.0)) -> np.ndarray:
    """max over orientations of max(black-hat, top-hat) with a line of ``length`` px (step 1).
    A line at angle a detects structures thinner than ``length`` across a."""
    out = np.zeros(grey.shape, np.float32)
    for a in angles:
        k = _line_kernel(length, a)
        black = cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, k)
        top = cv2.morphologyEx(grey, cv2.MORPH_TOPHAT, k)
        out = np.maximum(out, np.maximum(black, top))
    return out


def _polygon(shape, points, value=1) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.round(points).astype(np.int32)], value)
    return m.astype(bool)


def _hull(lm: np.ndarray, shape) -> np.ndarray:
    """The face's hull: the jaw line and the brows (no ears, no background)."""
    hull = cv2.convexHull(np.concatenate([lm[:17], lm[17:27]]).astype(np.float32))
    return _polygon(shape, hull[:, 0])


def _unit_superellipse(p: float, n: int = LENS_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of n points on |x|^p + |y|^p = 1, from (1, 0) round."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    return np.sign(c) * np.abs(c) ** (2 / p), np.sign(s) * np.abs(s) ** (2 / p)


def trace_lenses(response: np.ndarray, lm: np.ndarray, d: float) -> tuple[np.ndarray, ...]:
    """The two lens outlines (left, right; (LENS_POINTS, 2) each, from the outer end round)
    in the aligned crop along which ``response`` is strongest (step 4)."""
    eyes = (lm[36:42], lm[42:48])
    middle = (eyes[0].mean(axis=0) + eyes[1].mean(axis=0)) / 2
    dx, dy = (g.ravel() for g in np.meshgrid(LENS_DX * d, LENS_DY * d, indexing="ij"))
    best, best_score = (LENS_A[-1] * d, LENS_B[-1] * d, 2.0, 0.0, 0.0), -np.inf
    for p in LENS_P:
        ux, uy = _unit_superellipse(p)
        for a in LENS_A * d:
            for b in LENS_B * d:
                score = np.zeros(len(dx))
                ok = d / 2 + dx - a >= BRIDGE_FREE * d
                for side, eye in ((-1.0, eyes[0]), (1.0, eyes[1])):
                    cx, cy = middle[0] + side * (d / 2 + dx), middle[1] + dy
                    level = (
                        np.abs((eye[None, :, 0] - cx[:, None]) / a) ** p
                        + np.abs((eye[None, :, 1] - cy[:, None]) / b) ** p
                    )
                    ok &= level.max(axis=1) <= EYE_INSIDE
                    xs = (cx[:, None] + side * a * ux[None]).astype(np.float32)
                    ys = (cy[:, None] + b * uy[None]).astype(np.float32)
                    score += cv2.remap(
                        response, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
                    ).mean(axis=1)
                score[~ok] = -np.inf
                i = int(np.argmax(score))
                if score[i] > best_score:
                    best, best_score = (a, b, p, dx[i], dy[i]), score[i]
    a, b, p, ox, oy = best  # without a lens holding both eyes: the largest ellipses
    ux, uy = _unit_superellipse(p)
    y = middle[1] + oy + b * uy
    return tuple(
        np.column_stack([middle[0] + side * (d / 2 + ox + a * ux), y]) for side in (-1.0, 1.0)
    )


def _strength(response: np.ndarray, outline: np.ndarray, level: float) -> np.ndarray:
    """min(1, response / level) at the points of a closed outline, averaged over 5 points
    along it."""
    xs, ys = outline[:, 0].astype(np.float32), outline[:, 1].astype(np.float32)
    r = cv2.remap(response, xs[None], ys[None], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)[0]
    s = np.minimum(1.0, r / level)
    return np.mean([np.roll(s, k) for k in range(-2, 3)], axis=0).astype(np.float32)


def find_glasses(photo: np.ndarray, landmarks: np.ndarray) -> Glasses:
    """Detect glasses in an RGB photo (uint8 or float in [0, 1]) with its 68 landmarks and
    mask their frame (module docstring)."""
    photo = to_float(photo)
    h, w = photo.shape[:2]
    grey = cv2.cvtColor(np.ascontiguousarray(photo, np.float32), cv2.COLOR_RGB2GRAY)
    a = _alignment(np.asarray(landmarks, float))
    crop = cv2.warpAffine(
        grey, a, (CROP_SIZE, CROP_SIZE), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    lm = np.asarray(landmarks, float) @ a[:, :2].T + a[:, 2]
    d = CROP_EYE_DISTANCE
    length = max(3, int(round(LINE_LENGTH * d)) | 1)
    shape = (CROP_SIZE, CROP_SIZE)
    horizontal = line_response(crop, length, angles=(90.0,))
    face = face_mask(lm, shape)
    spread = max(float(np.percentile(horizontal[face], 90)) if face.any() else 1.0, MIN_SPREAD)
    # the nose bridge, between the inner eye corners, below the brows
    x0, x1 = lm[39, 0], lm[42, 0]
    margin = 0.15 * (x1 - x0)
    brows = max(lm[21, 1], lm[22, 1]) + BROW_MARGIN * d
    y0 = max(brows, min(lm[37:39, 1].min(), lm[43:45, 1].min()) - 0.2 * d)
    rows = horizontal[max(0, int(y0)) : int(lm[29, 1]) + 1, int(x0 + margin) : int(x1 - margin) + 1]
    profile = rows.mean(axis=1) if rows.size else np.zeros(1)
    score = float(profile.max()) / spread
    bridge_row = max(0, int(y0)) + int(profile.argmax())
    # the lower rims: under each eye, across its width, the best row; the weaker eye counts
    rims = []
    for lids, outer, inner in ((lm[40:42], lm[36], lm[39]), (lm[46:48], lm[45], lm[42])):
        top = int(lids[:, 1].max() + RIM_BAND[0] * d)
        bottom = int(lids[:, 1].max() + RIM_BAND[1] * d)
        xa, xb = sorted([int(outer[0]), int(inner[0])])
        band = horizontal[max(0, top) : bottom + 1, max(0, xa) : xb + 1]
        rims.append(float(band.mean(axis=1).max()) / spread if band.size else 0.0)
    rim_score = min(rims)
    detected = score >= DETECTION_SCORE and rim_score >= RIM_SCORE
    mask = np.zeros((h, w), bool)
    if detected:
        response = line_response(crop, length)
        level = FRAME_RESPONSE * max(float(np.percentile(response[face], 90)), 1e-3)
        zone = np.zeros(shape, np.uint8)
        for eye in (lm[36:42], lm[42:48]):
            centre = (int(eye[:, 0].mean()), int(eye[:, 1].mean()))
            axes = (int(LENS_HALF_WIDTH * d), int(LENS_HALF_HEIGHT * d))
            inner = (int(RIM_INNER * axes[0]), int(RIM_INNER * axes[1]))
            cv2.ellipse(zone, centre, axes, 0, 0, 360, 1, -1)
            cv2.ellipse(zone, centre, inner, 0, 0, 360, 0, -1)
        half = int(round(BRIDGE_HALF_HEIGHT * d))
        cv2.rectangle(zone, (int(x0), bridge_row - half), (int(x1), bridge_row + half), 1, -1)
        zone &= _hull(lm, shape).astype(np.uint8)
        keep_out = np.zeros(shape, np.uint8)
        pad = max(1, int(round(EYE_MARGIN * d)))
        for eye in (lm[36:42], lm[42:48]):
            cv2.fillPoly(keep_out, [np.round(eye).astype(np.int32)], 1)
        keep_out = cv2.dilate(keep_out, np.ones((2 * pad + 1, 2 * pad + 1), np.uint8))
        eyes_out = keep_out.copy()  # the traced outline may cross the brows, never the eyes
        for brow in (lm[17:22], lm[22:27]):
            cv2.polylines(
                keep_out, [np.round(brow).astype(np.int32)], False, 1, thickness=2 * pad + 1
            )
        # the nose off the bridge: its outline is a thin line too in a turned view
        nose = np.zeros(shape, np.uint8)
        cv2.fillPoly(
            nose, [np.round(cv2.convexHull(lm[27:36].astype(np.float32))[:, 0]).astype(np.int32)], 1
        )
        nose[max(0, bridge_row - half) : bridge_row + half + 1] = 0
        keep_out |= nose
        frame = (response > level) & zone.astype(bool)
        lenses = trace_lenses(cv2.GaussianBlur(response, (3, 3), 0.7), lm, d)
        inner = [lens[np.argmin(np.abs(lens[:, 0] - (x0 + x1) / 2))] for lens in lenses]
        bridge = np.array([[inner[0][0], bridge_row], [inner[1][0], bridge_row]], float)
        band = np.zeros(shape, np.uint8)
        thickness = max(1, int(round(OUTLINE_BAND * d)))
        cv2.polylines(
            band, [np.round(lens).astype(np.int32) for lens in lenses], True, 1, thickness=thickness
        )
        cv2.polylines(band, [np.round(bridge).astype(np.int32)], False, 1, thickness=thickness)
        # the response alone stays off the brows (a brow is a dark line too); the traced
        # outline's band is the frame wherever it runs, over the brows as well: a top bar
        # left on the brows is a half-removed frame
        frame = (frame & ~keep_out.astype(bool)) | (band.astype(bool) & ~eyes_out.astype(bool))
        frame = cv2.dilate(frame.astype(np.uint8), np.ones((3, 3), np.uint8))
        back = cv2.warpAffine(frame, a, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP)
        mask = back.astype(bool)
        nearby = cv2.dilate(response, np.ones((3, 3), np.uint8))
        strength = tuple(_strength(nearby, lens, level) for lens in lenses)
        to_photo = cv2.invertAffineTransform(a)
        lenses_photo = tuple(lens @ to_photo[:, :2].T + to_photo[:, 2] for lens in lenses)
        return Glasses(
            score,
            rim_score,
            detected,
            mask,
            lenses_photo,
            strength,
            bridge @ to_photo[:, :2].T + to_photo[:, 2],
        )
    return Glasses(score, rim_score, detected, mask)
